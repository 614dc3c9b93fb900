#include "ilcan/config/trajectory_config.hpp"

#include <cmath>
#include <fstream>
#include <numbers>
#include <sstream>
#include <utility>

#include "ilcan/config/robot_config.hpp"
#include "yaml_reader.hpp"
#include "ilcan/io/read_file.hpp"

namespace ilcan::config {

using detail::Problems;

namespace {

// Ranges accepted in files: wide enough for any arm of this class, narrow enough to catch
// unit mistakes (mm for m, degrees for rad).
constexpr double kMaxCoordinate_m = 5.0;
constexpr double kMaxRest_s = 60.0;
constexpr double kMaxPosture_rad = 20.0;
constexpr double kMinLength_m = 1e-6;

std::optional<Plane> parse_plane(Problems& p, const YAML::Node& m, const std::string& path) {
  const auto s = detail::get_string(p, m, path, "plane", false);
  if (!s) return std::nullopt;
  if (*s == "xy") return Plane::kXY;
  if (*s == "yz") return Plane::kYZ;
  if (*s == "xz") return Plane::kXZ;
  p.add(m["plane"], path + ".plane", "expected one of: xy, yz, xz, found '" + *s + "'");
  return std::nullopt;
}

// A list of 3 numbers, only when the key is present.
bool get_optional_vec3(Problems& p, const YAML::Node& m, const std::string& path, const char* key,
                       double lo, double hi, std::array<double, 3>& out) {
  if (!m[key].IsDefined()) return false;
  return detail::get_vec3(p, m, path, key, lo, hi, out);
}

SquarePath parse_square(Problems& p, const YAML::Node& n, const std::string& path) {
  detail::check_keys(
      p, n, path,
      {"type", "centre_m", "side_m", "plane", "start_corner", "direction", "corner_rest_s"});
  SquarePath s;
  get_optional_vec3(p, n, path, "centre_m", -kMaxCoordinate_m, kMaxCoordinate_m, s.centre_m);
  s.side_m = detail::get_double(p, n, path, "side_m", false, kMinLength_m, 3.0).value_or(s.side_m);
  s.plane = parse_plane(p, n, path).value_or(s.plane);
  if (n["start_corner"].IsDefined()) {
    std::array<double, 2> c{};
    if (detail::get_vec<2>(p, n, path, "start_corner", -1.0, 1.0, c)) {
      if ((c[0] != 1.0 && c[0] != -1.0) || (c[1] != 1.0 && c[1] != -1.0))
        p.add(n["start_corner"], path + ".start_corner",
              "expected two signs [±1, ±1] along the plane's (u, v) axes");
      else
        s.start_corner = {static_cast<int>(c[0]), static_cast<int>(c[1])};
    }
  }
  if (const auto d = detail::get_string(p, n, path, "direction", false)) {
    if (*d == "ccw")
      s.counter_clockwise = true;
    else if (*d == "cw")
      s.counter_clockwise = false;
    else
      p.add(n["direction"], path + ".direction", "expected ccw or cw, found '" + *d + "'");
  }
  s.corner_rest_s = detail::get_double(p, n, path, "corner_rest_s", false, 0.0, kMaxRest_s)
                        .value_or(s.corner_rest_s);
  return s;
}

LinePath parse_line(Problems& p, const YAML::Node& n, const std::string& path) {
  detail::check_keys(p, n, path, {"type", "from_m", "to_m"});
  LinePath l;
  const bool a =
      detail::get_vec3(p, n, path, "from_m", -kMaxCoordinate_m, kMaxCoordinate_m, l.from_m);
  const bool b = detail::get_vec3(p, n, path, "to_m", -kMaxCoordinate_m, kMaxCoordinate_m, l.to_m);
  if (a && b) {
    const double d =
        std::hypot(l.to_m[0] - l.from_m[0], l.to_m[1] - l.from_m[1], l.to_m[2] - l.from_m[2]);
    if (d < kMinLength_m)
      p.add(n["to_m"], path + ".to_m", "expected a point at least 1 µm away from from_m");
  }
  return l;
}

CirclePath parse_circle(Problems& p, const YAML::Node& n, const std::string& path) {
  detail::check_keys(p, n, path,
                     {"type", "centre_m", "radius_m", "plane", "start_angle_rad", "sweep_rad"});
  CirclePath c;
  detail::get_vec3(p, n, path, "centre_m", -kMaxCoordinate_m, kMaxCoordinate_m, c.centre_m);
  c.radius_m = detail::get_double(p, n, path, "radius_m", true, kMinLength_m, 3.0).value_or(0);
  c.plane = parse_plane(p, n, path).value_or(c.plane);
  c.start_angle_rad = detail::get_double(p, n, path, "start_angle_rad", false,
                                         -2 * std::numbers::pi, 2 * std::numbers::pi)
                          .value_or(0);
  const auto sweep = detail::get_double(p, n, path, "sweep_rad", true, -20 * std::numbers::pi,
                                        20 * std::numbers::pi);
  if (sweep && *sweep == 0.0)
    p.add(n["sweep_rad"], path + ".sweep_rad", "expected a non-zero angle [rad]");
  c.sweep_rad = sweep.value_or(0);
  return c;
}

PointsPath parse_points(Problems& p, const YAML::Node& n, const std::string& path) {
  detail::check_keys(p, n, path, {"type", "points_m", "rest_s"});
  PointsPath pts;
  const YAML::Node list = n["points_m"];
  const std::string key = path + ".points_m";
  if (!list.IsDefined()) {
    p.add(n, key, "missing (expected a list of at least 2 points [x, y, z] in m)");
  } else if (!list.IsSequence() || list.size() < 2) {
    p.add(list, key, "expected a list of at least 2 points [x, y, z] in m");
  } else {
    for (std::size_t i = 0; i < list.size(); ++i) {
      std::array<double, 3> q{};
      const std::string at = key + "[" + std::to_string(i) + "]";
      if (!list[i].IsSequence() || list[i].size() != 3) {
        p.add(list[i], at, "expected a point [x, y, z] in m");
        continue;
      }
      bool ok = true;
      for (std::size_t k = 0; k < 3 && ok; ++k) {
        double v = 0;
        if (!list[i][k].IsScalar() || !YAML::convert<double>::decode(list[i][k], v) ||
            !(v >= -kMaxCoordinate_m && v <= kMaxCoordinate_m)) {
          p.add(list[i][k], at + "[" + std::to_string(k) + "]",
                "expected a number in [-5, 5] m, found '" +
                    (list[i][k].IsScalar() ? list[i][k].Scalar() : std::string("<not a number>")) +
                    "'");
          ok = false;
        }
        q[k] = v;
      }
      if (!ok) continue;
      if (!pts.points_m.empty()) {
        const auto& b = pts.points_m.back();
        if (std::hypot(q[0] - b[0], q[1] - b[1], q[2] - b[2]) < kMinLength_m) {
          p.add(list[i], at, "expected a point at least 1 µm away from the previous one");
          continue;
        }
      }
      pts.points_m.push_back(q);
    }
  }
  pts.rest_s = detail::get_double(p, n, path, "rest_s", false, 0.0, kMaxRest_s).value_or(0);
  return pts;
}

void parse_limits(Problems& p, const YAML::Node& root, MotionLimits& l) {
  const YAML::Node n = root["limits"];
  if (!n.IsDefined()) return;
  if (!n.IsMap()) {
    p.add(n, "limits", "expected {velocity_m_s, acceleration_m_s2, jerk_m_s3}");
    return;
  }
  detail::check_keys(p, n, "limits", {"velocity_m_s", "acceleration_m_s2", "jerk_m_s3"});
  l.velocity_m_s = detail::get_double(p, n, "limits", "velocity_m_s", false, 1e-3, 10.0)
                       .value_or(l.velocity_m_s);
  l.acceleration_m_s2 = detail::get_double(p, n, "limits", "acceleration_m_s2", false, 1e-3, 1e3)
                            .value_or(l.acceleration_m_s2);
  l.jerk_m_s3 =
      detail::get_double(p, n, "limits", "jerk_m_s3", false, 1e-2, 1e6).value_or(l.jerk_m_s3);
}

void parse_path(Problems& p, const YAML::Node& root, TrajectorySpec& spec) {
  const YAML::Node n = root["path"];
  const char* kExpected = "a mapping with type: square | line | circle | points";
  if (!n.IsDefined()) {
    p.add(root, "path", std::string("missing (expected ") + kExpected + ")");
    return;
  }
  if (!n.IsMap()) {
    p.add(n, "path", std::string("expected ") + kExpected);
    return;
  }
  const auto type = detail::get_string(p, n, "path", "type", true);
  if (!type) return;
  if (*type == "square") {
    spec.path = parse_square(p, n, "path");
  } else if (*type == "line") {
    spec.path = parse_line(p, n, "path");
  } else if (*type == "circle") {
    spec.path = parse_circle(p, n, "path");
  } else if (*type == "points") {
    spec.path = parse_points(p, n, "path");
  } else {
    p.add(n["type"], "path.type",
          "expected one of: square, line, circle, points, found '" + *type + "'");
  }
}

}  // namespace

TrajectorySpec default_square() {
  TrajectorySpec s;
  s.name = "square";
  s.source = "<built-in>";
  s.path = SquarePath{};
  return s;
}

std::string_view plane_name(Plane p) noexcept {
  switch (p) {
    case Plane::kXY:
      return "xy";
    case Plane::kYZ:
      return "yz";
    case Plane::kXZ:
      return "xz";
  }
  return "?";
}

TrajectorySpec parse_trajectory(std::string_view yaml, const std::string& source) {
  Problems p(source);
  YAML::Node root;
  try {
    root = YAML::Load(std::string(yaml));
  } catch (const YAML::Exception& e) {
    p.add_line(e.mark.line + 1, "<yaml>", "not valid YAML: " + e.msg);
    throw ConfigError(p.list());
  }
  if (!root.IsMap()) {
    p.add_line(1, "<top>", "expected a mapping with name, limits, path, ...");
    throw ConfigError(p.list());
  }
  detail::check_keys(p, root, "<top>",
                     {"name", "seed_posture_rad", "rpy_WE_rad", "rest_before_s", "rest_after_s",
                      "limits", "path"});
  TrajectorySpec spec;
  spec.source = source;
  if (auto v = detail::get_string(p, root, "<top>", "name", false)) spec.name = *v;
  if (root["seed_posture_rad"].IsDefined())
    detail::get_vec<6>(p, root, "<top>", "seed_posture_rad", -kMaxPosture_rad, kMaxPosture_rad,
                       spec.seed_posture_rad);
  std::array<double, 3> rpy{};
  if (get_optional_vec3(p, root, "<top>", "rpy_WE_rad", -7.0, 7.0, rpy)) spec.rpy_WE_rad = rpy;
  spec.rest_before_s = detail::get_double(p, root, "<top>", "rest_before_s", false, 0.0, kMaxRest_s)
                           .value_or(spec.rest_before_s);
  spec.rest_after_s = detail::get_double(p, root, "<top>", "rest_after_s", false, 0.0, kMaxRest_s)
                          .value_or(spec.rest_after_s);
  parse_limits(p, root, spec.limits);
  parse_path(p, root, spec);
  if (!p.list().empty()) throw ConfigError(p.list());
  return spec;
}

TrajectorySpec load_trajectory(const std::string& path) {
  try {
    return parse_trajectory(io::read_file(path, io::kMaxTextFile, "trajectory file"), path);
  } catch (const io::ReadError& e) {
    throw ConfigError({e.what()});
  }
}

}  // namespace ilcan::config
