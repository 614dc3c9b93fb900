// The trajectory file loader: the shipped files load (square.yaml is the built-in default);
// every bad input is reported with file:line, the key and what was expected; unknown keys are
// errors.
#include "ilcan/config/trajectory_config.hpp"

#include <gtest/gtest.h>

#include <numbers>
#include <string>

#include "ilcan/config/robot_config.hpp"

using ilcan::config::CirclePath;
using ilcan::config::ConfigError;
using ilcan::config::LinePath;
using ilcan::config::load_trajectory;
using ilcan::config::parse_trajectory;
using ilcan::config::Plane;
using ilcan::config::PointsPath;
using ilcan::config::SquarePath;
using ilcan::config::TrajectorySpec;

namespace {

std::string src(const std::string& rel) { return std::string(ILCAN_SOURCE_DIR) + "/" + rel; }

std::string error_of_text(const std::string& yaml) {
  try {
    (void)parse_trajectory(yaml, "traj.yaml");
  } catch (const ConfigError& e) {
    return e.what();
  }
  ADD_FAILURE() << "expected a ConfigError for:\n" << yaml;
  return {};
}

std::string error_of_file(const std::string& rel) {
  try {
    (void)load_trajectory(src(rel));
  } catch (const ConfigError& e) {
    return e.what();
  }
  ADD_FAILURE() << "expected a ConfigError for " << rel;
  return {};
}

void expect_has(const std::string& text, const std::string& part) {
  EXPECT_NE(text.find(part), std::string::npos) << "missing '" << part << "' in:\n" << text;
}

TEST(TrajectoryConfig, DefaultSquareIsThePapersPath) {
  const TrajectorySpec s = ilcan::config::default_square();
  EXPECT_EQ(s.name, "square");
  EXPECT_EQ(s.source, "<built-in>");
  EXPECT_DOUBLE_EQ(s.limits.velocity_m_s, 1.0);  // method paper: 1 m/s, 12.5 m/s²
  EXPECT_DOUBLE_EQ(s.limits.acceleration_m_s2, 12.5);
  EXPECT_DOUBLE_EQ(s.seed_posture_rad[4], -std::numbers::pi / 2);  // home: tool down
  EXPECT_FALSE(s.rpy_WE_rad.has_value());
  const auto* sq = std::get_if<SquarePath>(&s.path);
  ASSERT_NE(sq, nullptr);
  EXPECT_DOUBLE_EQ(sq->side_m, 0.1);
  EXPECT_EQ(sq->plane, Plane::kYZ);
  EXPECT_EQ(sq->centre_m, (std::array<double, 3>{0.89, 0.0, 1.295}));  // facts.md home TCP
}

TEST(TrajectoryConfig, ShippedSquareEqualsTheBuiltInDefault) {
  const TrajectorySpec a = load_trajectory(src("config/trajectories/square.yaml"));
  const TrajectorySpec b = ilcan::config::default_square();
  EXPECT_EQ(a.source, src("config/trajectories/square.yaml"));
  EXPECT_EQ(a.name, b.name);
  EXPECT_EQ(a.seed_posture_rad, b.seed_posture_rad);
  EXPECT_EQ(a.rpy_WE_rad, b.rpy_WE_rad);
  EXPECT_EQ(a.rest_before_s, b.rest_before_s);
  EXPECT_EQ(a.rest_after_s, b.rest_after_s);
  EXPECT_EQ(a.limits.velocity_m_s, b.limits.velocity_m_s);
  EXPECT_EQ(a.limits.acceleration_m_s2, b.limits.acceleration_m_s2);
  EXPECT_EQ(a.limits.jerk_m_s3, b.limits.jerk_m_s3);
  const auto& x = std::get<SquarePath>(a.path);
  const auto& y = std::get<SquarePath>(b.path);
  EXPECT_EQ(x.centre_m, y.centre_m);
  EXPECT_EQ(x.side_m, y.side_m);
  EXPECT_EQ(x.plane, y.plane);
  EXPECT_EQ(x.start_corner, y.start_corner);
  EXPECT_EQ(x.counter_clockwise, y.counter_clockwise);
  EXPECT_EQ(x.corner_rest_s, y.corner_rest_s);
}

TEST(TrajectoryConfig, ShippedExamplesLoad) {
  const TrajectorySpec c = load_trajectory(src("config/trajectories/circle.yaml"));
  const auto& circle = std::get<CirclePath>(c.path);
  EXPECT_EQ(c.name, "circle");
  EXPECT_DOUBLE_EQ(circle.radius_m, 0.04);
  EXPECT_DOUBLE_EQ(circle.sweep_rad, 2 * std::numbers::pi);
  const TrajectorySpec p = load_trajectory(src("config/trajectories/pick_place.yaml"));
  const auto& pts = std::get<PointsPath>(p.path);
  ASSERT_EQ(pts.points_m.size(), 4u);
  EXPECT_DOUBLE_EQ(pts.points_m[2][0], 0.95);
  EXPECT_DOUBLE_EQ(pts.rest_s, 0.1);
  EXPECT_DOUBLE_EQ(p.limits.velocity_m_s, 0.5);
  // Absent keys keep their defaults.
  EXPECT_EQ(p.seed_posture_rad, ilcan::config::default_square().seed_posture_rad);
}

TEST(TrajectoryConfig, ParsesEveryKey) {
  const TrajectorySpec s = parse_trajectory(
      "name: l\n"
      "seed_posture_rad: [0.1, 0.2, 0.3, 0.4, -1.0, 0.5]\n"
      "rpy_WE_rad: [3.14, 0, 0.5]\n"
      "rest_before_s: 0\n"
      "rest_after_s: 1.5\n"
      "limits: {velocity_m_s: 0.25, acceleration_m_s2: 2, jerk_m_s3: 40}\n"
      "path: {type: line, from_m: [0.9, 0, 1.2], to_m: [0.9, 0.1, 1.2]}\n",
      "traj.yaml");
  EXPECT_EQ(s.name, "l");
  EXPECT_EQ(s.source, "traj.yaml");
  EXPECT_DOUBLE_EQ(s.seed_posture_rad[5], 0.5);
  ASSERT_TRUE(s.rpy_WE_rad.has_value());
  EXPECT_DOUBLE_EQ((*s.rpy_WE_rad)[2], 0.5);
  EXPECT_DOUBLE_EQ(s.rest_before_s, 0.0);
  EXPECT_DOUBLE_EQ(s.rest_after_s, 1.5);
  EXPECT_DOUBLE_EQ(s.limits.jerk_m_s3, 40);
  EXPECT_DOUBLE_EQ(std::get<LinePath>(s.path).to_m[1], 0.1);
  const TrajectorySpec q = parse_trajectory(
      "path: {type: square, plane: xz, start_corner: [1, -1], direction: cw, corner_rest_s: "
      "0.05}\n",
      "traj.yaml");
  const auto& sq = std::get<SquarePath>(q.path);
  EXPECT_EQ(sq.plane, Plane::kXZ);
  EXPECT_EQ(sq.start_corner, (std::array<int, 2>{1, -1}));
  EXPECT_FALSE(sq.counter_clockwise);
  EXPECT_DOUBLE_EQ(sq.corner_rest_s, 0.05);
  EXPECT_EQ(ilcan::config::plane_name(sq.plane), "xz");
}

TEST(TrajectoryConfig, UnknownKeysAreErrorsWithLineAndExpectedKeys) {
  const std::string m = error_of_file("tests/data/trajectories/unknown_key.yaml");
  expect_has(m, "unknown_key.yaml:6: path.centre: unknown key (expected one of: type, centre_m");
  const std::string t = error_of_text(
      "name: x\nspeed: 3\npath: {type: line, from_m: [0.9, 0, 1], "
      "to_m: [0.9, 0.1, 1]}\n");
  expect_has(t, "traj.yaml:2: <top>.speed: unknown key (expected one of: name, seed_posture_rad");
  const std::string l = error_of_text("limits: {velocity: 1}\npath: {type: square}\n");
  expect_has(l, "traj.yaml:1: limits.velocity: unknown key");
}

TEST(TrajectoryConfig, BadWaypointsNameTheirIndexAndLine) {
  const std::string m = error_of_file("tests/data/trajectories/bad_points.yaml");
  expect_has(m, "bad_points.yaml:9: path.points_m[2]: expected a point [x, y, z] in m");
  expect_has(m,
             "bad_points.yaml:11: path.points_m[4]: expected a point at least 1 µm away from "
             "the previous one");
  expect_has(error_of_text("path: {type: points, points_m: [[0.9, 0, 1]]}\n"),
             "traj.yaml:1: path.points_m: expected a list of at least 2 points");
}

TEST(TrajectoryConfig, OutOfRangeValuesAreEachReported) {
  const std::string m = error_of_file("tests/data/trajectories/bad_limits.yaml");
  expect_has(m,
             "bad_limits.yaml:3: <top>.rest_after_s: expected a number in [0.000000, "
             "60.000000], found '-0.3'");
  expect_has(m, "bad_limits.yaml:5: limits.velocity_m_s: expected a number in");
  expect_has(m, "bad_limits.yaml:10: path.to_m[0]: expected a list of 3 numbers in");
  expect_has(m, "found '890'");
}

TEST(TrajectoryConfig, PathTypeAndFieldsAreChecked) {
  expect_has(error_of_text("name: x\n"),
             "traj.yaml:1: path: missing (expected a mapping with "
             "type: square | line | circle | points)");
  expect_has(error_of_text("path: {type: spiral}\n"),
             "traj.yaml:1: path.type: expected one of: square, line, circle, points, found "
             "'spiral'");
  expect_has(error_of_text("path: {side_m: 1}\n"), "path.type: missing");
  expect_has(error_of_text("path:\n  type: square\n  plane: yx\n"),
             "traj.yaml:3: path.plane: expected one of: xy, yz, xz, found 'yx'");
  expect_has(error_of_text("path:\n  type: square\n  start_corner: [0, 1]\n"),
             "traj.yaml:3: path.start_corner: expected two signs");
  expect_has(error_of_text("path:\n  type: square\n  direction: left\n"),
             "traj.yaml:3: path.direction: expected ccw or cw, found 'left'");
  expect_has(error_of_text("path:\n  type: circle\n  centre_m: [0.9, 0, 1.3]\n  radius_m: 0.05\n"
                           "  sweep_rad: 0\n"),
             "traj.yaml:5: path.sweep_rad: expected a non-zero angle");
  expect_has(error_of_text("path: {type: circle, centre_m: [0.9, 0, 1.3], sweep_rad: 1}\n"),
             "path.radius_m: missing (expected a number in");
  expect_has(error_of_text("path:\n  type: line\n  from_m: [0.9, 0, 1.3]\n  to_m: [0.9, 0, 1.3]\n"),
             "traj.yaml:4: path.to_m: expected a point at least 1 µm away from from_m");
  expect_has(error_of_text("seed_posture_rad: [0, 0, 0]\npath: {type: square}\n"),
             "traj.yaml:1: <top>.seed_posture_rad: expected a list of 6 numbers");
}

TEST(TrajectoryConfig, NotYamlOrNoFileIsReportedWithThePath) {
  const std::string m = error_of_file("tests/data/trajectories/not_yaml.yaml");
  expect_has(m, "not_yaml.yaml:");
  expect_has(m, "not valid YAML");
  expect_has(error_of_file("tests/data/trajectories/missing.yaml"),
             "missing.yaml: cannot open the trajectory file");
  expect_has(error_of_text("- a\n- b\n"), "traj.yaml:1: <top>: expected a mapping");
}

}  // namespace
