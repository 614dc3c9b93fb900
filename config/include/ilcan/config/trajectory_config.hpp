// Trajectory definitions: the Cartesian TCP path a run follows, its motion limits and the rest
// before and after it, as plain structs loaded from YAML (issue 4, "Trajectory").
//
// The paper's test path (method paper, Sec. "Experimental study"; reference/facts.md) is a
// 10 cm × 10 cm square in the Y-Z plane with fixed orientation, v ≤ 1 m/s, a ≤ 12.5 m/s²,
// stopping at each corner; default_square() is that path centred at the home TCP
// (0.89, 0, 1.295) m of q = [0, 0, 0, 0, −90°, 0]. The tool orientation is held fixed over the
// whole path: either the one given (rpy_WE_rad) or the one at the seed posture.
//
// File format (config/trajectories/square.yaml is the default; every key but `path` is
// optional and defaults to the value below; unknown keys are errors):
//   name: square
//   seed_posture_rad: [0, 0, 0, 0, -1.5707963267948966, 0]   # IK start, picks the branch
//   rpy_WE_rad: [r, p, y]            # held orientation of E in W; absent: that of the seed
//   rest_before_s: 0.2
//   rest_after_s: 0.3
//   limits: {velocity_m_s: 1.0, acceleration_m_s2: 12.5, jerk_m_s3: 1500}
//   path:                            # exactly one of the four types:
//     type: square                   # centre_m, side_m, plane, start_corner, direction,
//                                    # corner_rest_s
//     type: line                     # from_m, to_m
//     type: circle                   # centre_m, radius_m, plane, start_angle_rad, sweep_rad
//     type: points                   # points_m: [[x, y, z], ...], rest_s
// Planes name the in-plane axes (u, v): xy → (x, y), yz → (y, z), xz → (x, z); angles and
// "ccw" turn from u towards v.
#pragma once

#include <array>
#include <optional>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

namespace ilcan::config {

//! Limits of the TCP motion along the path (the timing profile of every move respects them).
struct MotionLimits {
  double velocity_m_s = 1.0;        //!< largest path speed [m/s] (paper: 1 m/s)
  double acceleration_m_s2 = 12.5;  //!< largest TCP acceleration [m/s^2] (paper: 12.5 m/s^2)
  //! Largest path jerk [m/s^3]. Not in the paper (its profile is not jerk-limited); 1500 m/s^3
  //! keeps the paper's 1 m/s peak on a 10 cm side (≈ 0.198 s a side instead of its 0.18 s).
  double jerk_m_s3 = 1500.0;
};

//! A plane spanned by two world axes (u, v); its normal is u × v.
enum class Plane {
  kXY,  //!< u = x, v = y
  kYZ,  //!< u = y, v = z
  kXZ,  //!< u = x, v = z (normal −y)
};

//! A square traversed corner to corner, at rest at each corner.
struct SquarePath {
  std::array<double, 3> centre_m{0.89, 0.0, 1.295};  //!< centre in W [m] (home TCP)
  double side_m = 0.1;                               //!< side length [m]
  Plane plane = Plane::kYZ;                          //!< plane of the square
  //! Start corner as signs (±1) along (u, v): {-1, -1} is the corner with the smallest u and v.
  std::array<int, 2> start_corner{-1, -1};
  bool counter_clockwise = true;  //!< turn from u towards v (first move along ±u)
  double corner_rest_s = 0.0;     //!< extra rest at each of the 3 inner corners [s]
};

//! A straight line, rest to rest.
struct LinePath {
  std::array<double, 3> from_m{};  //!< start point in W [m]
  std::array<double, 3> to_m{};    //!< end point in W [m]
};

//! A circular arc (or several turns), rest to rest, one timing profile along its length.
struct CirclePath {
  std::array<double, 3> centre_m{};  //!< centre in W [m]
  double radius_m = 0;               //!< radius [m]
  Plane plane = Plane::kYZ;          //!< plane of the circle
  double start_angle_rad = 0;        //!< angle of the start point from u towards v [rad]
  double sweep_rad = 0;              //!< signed angle travelled [rad] (2π: one full turn)
};

//! Straight moves through a list of waypoints, at rest at each.
struct PointsPath {
  std::vector<std::array<double, 3>> points_m;  //!< waypoints in W [m], at least 2
  double rest_s = 0.0;                          //!< extra rest at each inner waypoint [s]
};

//! The geometry of the path.
using PathSpec = std::variant<SquarePath, LinePath, CirclePath, PointsPath>;

//! A complete trajectory definition (what make_trajectory() in model/ turns into joints).
struct TrajectorySpec {
  std::string name = "square";  //!< trajectory name (goes into the tables header)
  std::string source;           //!< file it came from ("<built-in>" for defaults)
  //! Joint posture the inverse kinematics starts from [rad]: it picks the solution branch, and
  //! its tool orientation is held when rpy_WE_rad is absent. Default: the home posture.
  std::array<double, 6> seed_posture_rad{0.0, 0.0, 0.0, 0.0, -1.5707963267948966, 0.0};
  //! Held orientation of E in W, roll-pitch-yaw (R = Rz(y) Ry(p) Rx(r)) [rad]; absent: the
  //! orientation at seed_posture_rad.
  std::optional<std::array<double, 3>> rpy_WE_rad;
  double rest_before_s = 0.2;    //!< at rest at the start point before the motion [s]
  double rest_after_s = 0.3;     //!< at rest at the end point after the motion [s]
  MotionLimits limits;           //!< TCP motion limits
  PathSpec path = SquarePath{};  //!< the geometry
};

//! The paper's square (the defaults of every struct above), name "square".
[[nodiscard]] TrajectorySpec default_square();

//! Name of a plane as written in files ("xy", "yz", "xz").
[[nodiscard]] std::string_view plane_name(Plane p) noexcept;

//! Loads and validates a trajectory file.
//! @throws ConfigError (robot_config.hpp) listing every problem as "file:line: key: what was
//!         expected", unknown keys included.
[[nodiscard]] TrajectorySpec load_trajectory(const std::string& path);

//! Parses YAML text; `source` names it in messages. @throws ConfigError.
[[nodiscard]] TrajectorySpec parse_trajectory(std::string_view yaml, const std::string& source);

}  // namespace ilcan::config
