// Sampled Cartesian TCP motion with its time derivatives up to 4th order (issue 4).
//
// Every move (a square side, a line, an arc, a leg between waypoints) is rest to rest: a
// geometric curve p(s) parametrized by arc length s and one timing profile s(t).
//
// Timing profile (MotionProfile): the acceleration phase raises the path acceleration with a
// 7th-order "smoothstep" ramp a(τ) = a_p σ(τ/T_j), σ(u) = 35u⁴ − 84u⁵ + 70u⁶ − 20u⁷, holds a_p,
// and lowers it with the mirrored ramp; then a cruise at v_p, then the braking phase (the
// acceleration phase mirrored in time). σ's first three derivatives vanish at both ends, so
// jerk, snap and crackle (d⁵s/dt⁵) are continuous and the first discontinuous derivative is the
// 6th: joint derivatives up to 4th order exist, are continuous and bounded. Peaks:
//   jerk  = σ'(½)  a_p/T_j   = (35/16) a_p/T_j      → T_j = (35/16) a_p / j_max
//   snap  = max|σ''| a_p/T_j² ≈ 7.513 a_p/T_j²
// A ramp gains a_p T_j/2 of speed (σ(u) + σ(1−u) = 1), so an acceleration phase of length
// T_a = 2T_j + T_c reaching v_p covers v_p T_a/2 whatever the ramp's shape. With the paper's
// limits (1 m/s, 12.5 m/s²) and the default 1500 m/s³ a 10 cm side takes T_j = 18.2 ms,
// T_a = 98.2 ms (4.91 cm accelerating), 1.77 ms cruising (0.18 cm), 4.91 cm braking:
// 0.1982 s a side (the paper's jerk-unlimited profile: 4/2/4 cm, 0.18 s).
//
// Arcs: the tangential profile runs at a_max/√2 and v ≤ √(a_max r/√2), so that
// |a| = √(a_t² + (v²/r)²) ≤ a_max; the jerk limit applies to the tangential profile only.
//
// Derivatives along a curve (chain rule, ' = d/ds):
//   ẋ = p' ṡ,  ẍ = p'' ṡ² + p' s̈,  x⃛ = p''' ṡ³ + 3p'' ṡ s̈ + p' s⃛,
//   x⁗ = p'''' ṡ⁴ + 6p''' ṡ² s̈ + p'' (3 s̈² + 4 ṡ s⃛) + p' s⁗.
// Offline code: construction throws std::invalid_argument; evaluation does not.
#pragma once

#include <array>
#include <cstddef>
#include <vector>

#include "ilcan/config/trajectory_config.hpp"
#include "ilcan/model/types.hpp"

namespace ilcan::model {

//! Rest-to-rest motion over a distance with speed, acceleration and jerk limits (file comment).
class MotionProfile {
 public:
  //! A move of length 0: at rest at s = 0, duration 0.
  MotionProfile() = default;
  //! @throws std::invalid_argument when a value is not finite and > 0.
  MotionProfile(double distance_m, double v_max_m_s, double a_max_m_s2, double j_max_m_s3);

  //! s and its time derivatives 1…4 at t [m, m/s, m/s², m/s³, m/s⁴]; held at rest (s = 0 or
  //! distance) outside [0, duration].
  [[nodiscard]] std::array<double, 5> at(double t_s) const noexcept;

  [[nodiscard]] double distance_m() const noexcept { return distance_; }               //!< L [m]
  [[nodiscard]] double duration_s() const noexcept { return 2 * t_acc_ + t_cruise_; }  //!< [s]
  [[nodiscard]] double peak_velocity() const noexcept { return v_peak_; }      //!< v_p [m/s]
  [[nodiscard]] double peak_acceleration() const noexcept { return a_peak_; }  //!< a_p [m/s²]
  //! Peak jerk (35/16) a_p/T_j [m/s³].
  [[nodiscard]] double peak_jerk() const noexcept;
  //! Peak snap ≈ 7.513 a_p/T_j² [m/s⁴].
  [[nodiscard]] double peak_snap() const noexcept;
  [[nodiscard]] double ramp_s() const noexcept { return t_ramp_; }  //!< T_j, one ramp [s]
  [[nodiscard]] double acceleration_phase_s() const noexcept { return t_acc_; }  //!< T_a [s]
  [[nodiscard]] double cruise_s() const noexcept { return t_cruise_; }           //!< at v_p [s]

 private:
  // The acceleration phase on [0, T_a].
  [[nodiscard]] std::array<double, 5> accelerating(double tau) const noexcept;

  double distance_ = 0;
  double v_peak_ = 0;
  double a_peak_ = 0;
  double t_ramp_ = 0;
  double t_hold_ = 0;  // at a_p between the two ramps [s]
  double t_acc_ = 0;
  double t_cruise_ = 0;
};

//! Position and time derivatives 0…4 of the TCP in W: [m], [m/s], [m/s²], [m/s³], [m/s⁴].
using CartesianJet = std::array<Vector3d, 5>;

//! One rest-to-rest move along a line or a circular arc.
struct CartesianMove {
  double t_start_s = 0;         //!< start time on the path's clock [s]
  MotionProfile profile;        //!< timing along the curve
  bool arc = false;             //!< false: line, true: circular arc
  Vector3d p_start_W{0, 0, 0};  //!< start point [m]
  Vector3d p_end_W{0, 0, 0};    //!< end point [m]
  Vector3d u_W{0, 0, 0};        //!< line: unit direction; arc: unit vector centre → start
  Vector3d w_W{0, 0, 0};  //!< arc: unit vector in the plane, 90° ahead of u_W along the motion
  Vector3d centre_W{0, 0, 0};  //!< arc: centre [m]
  double radius_m = 0;         //!< arc: radius [m]

  //! The curve's point and its derivatives with respect to arc length s, 0…4.
  [[nodiscard]] CartesianJet curve(double s_m) const noexcept;
  [[nodiscard]] double t_end_s() const noexcept { return t_start_s + profile.duration_s(); }
};

//! A whole path: rest, moves (with rests between them), rest.
class CartesianPath {
 public:
  //! The path of a specification (its geometry, limits and rest times).
  //! @throws std::invalid_argument for degenerate or non-finite geometry or limits.
  [[nodiscard]] static CartesianPath from_spec(const config::TrajectorySpec& spec);

  //! The TCP jet at t [s] (t = 0 is the first sample; at rest before and after the motion).
  [[nodiscard]] CartesianJet at(double t_s) const noexcept;

  //! Total duration: rest before + moves + rests between + rest after [s].
  [[nodiscard]] double duration_s() const noexcept { return duration_; }
  //! The moves in order.
  [[nodiscard]] const std::vector<CartesianMove>& moves() const noexcept { return moves_; }
  //! Start point and the end point of every move (square: start corner, 3 corners, start).
  [[nodiscard]] std::vector<Vector3d> waypoints() const;
  //! The path's speed, acceleration and jerk limits.
  [[nodiscard]] const config::MotionLimits& limits() const noexcept { return limits_; }

 private:
  CartesianPath() = default;

  std::vector<CartesianMove> moves_;
  Vector3d p_start_W_{0, 0, 0};
  double duration_ = 0;
  config::MotionLimits limits_;
};

}  // namespace ilcan::model
