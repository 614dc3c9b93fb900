#include "ilcan/model/cartesian_path.hpp"

#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <variant>

namespace ilcan::model {

namespace {

// The acceleration ramp σ(u) = 35u⁴ − 84u⁵ + 70u⁶ − 20u⁷ on [0, 1], its derivatives and its
// first two integrals (Σ1(1) = 1/2, Σ2(1) = 5/36).
constexpr double kJerkFactor = 35.0 / 16.0;  // σ'(1/2): peak jerk = kJerkFactor a_p / T_j
constexpr double kSnapFactor = 7.5131884044;  // max |σ''| = 420 · 0.2² · 2√0.05 at (u − ½)² = 0.05

double sigma(double u) { return u * u * u * u * (35 + u * (-84 + u * (70 - 20 * u))); }
double sigma1(double u) { return 140 * u * u * u * (1 - u) * (1 - u) * (1 - u); }
double sigma2(double u) { return 420 * u * u * (1 - u) * (1 - u) * (1 - 2 * u); }
double sigma_int1(double u) {  // ∫σ = 7u⁵ − 14u⁶ + 10u⁷ − 2.5u⁸
  return u * u * u * u * u * (7 + u * (-14 + u * (10 - 2.5 * u)));
}
double sigma_int2(double u) {  // ∫∫σ = 7/6 u⁶ − 2u⁷ + 5/4 u⁸ − 5/18 u⁹
  return u * u * u * u * u * u * (7.0 / 6.0 + u * (-2 + u * (1.25 - u * 5.0 / 18.0)));
}

void require_positive(double v, const char* what) {
  if (!(std::isfinite(v) && v > 0))
    throw std::invalid_argument(std::string("motion profile: expected ") + what +
                                " finite and > 0, found " + std::to_string(v));
}

Vector3d vec(const std::array<double, 3>& a) { return {a[0], a[1], a[2]}; }

void require_finite(const Vector3d& p, const std::string& what) {
  if (!p.allFinite()) throw std::invalid_argument("trajectory path: " + what + " is not finite");
}

// The in-plane axes (u, v) of a plane.
std::pair<Vector3d, Vector3d> plane_axes(config::Plane p) {
  switch (p) {
    case config::Plane::kXY:
      return {Vector3d::UnitX(), Vector3d::UnitY()};
    case config::Plane::kYZ:
      return {Vector3d::UnitY(), Vector3d::UnitZ()};
    case config::Plane::kXZ:
      return {Vector3d::UnitX(), Vector3d::UnitZ()};
  }
  return {Vector3d::UnitX(), Vector3d::UnitY()};
}

}  // namespace

// --- MotionProfile ---------------------------------------------------------------------------

MotionProfile::MotionProfile(double distance_m, double v_max_m_s, double a_max_m_s2,
                             double j_max_m_s3) {
  require_positive(distance_m, "the distance [m]");
  require_positive(v_max_m_s, "the speed limit [m/s]");
  require_positive(a_max_m_s2, "the acceleration limit [m/s^2]");
  require_positive(j_max_m_s3, "the jerk limit [m/s^3]");
  const double L = distance_m;
  const double a = a_max_m_s2;
  const double j = j_max_m_s3;
  // Length of one acceleration phase reaching speed v, and the distance both phases cover.
  const double v_full = kJerkFactor * a * a / j;  // slowest speed at which a_p = a_max
  auto phase = [&](double v) {
    return v >= v_full ? v / a + kJerkFactor * a / j : 2 * std::sqrt(kJerkFactor * v / j);
  };
  double v = v_max_m_s;
  if (v * phase(v) > L * (1 + 1e-12)) {
    // No cruise: solve v T_a(v) = L, first assuming a_p = a_max (v²/a + v T_j = L), else in
    // the short-move regime (2 v √(c v / j) = L).
    const double T_j = kJerkFactor * a / j;
    v = 0.5 * a * (-T_j + std::sqrt(T_j * T_j + 4 * L / a));
    if (v < v_full) v = std::cbrt(L * L * j / (4 * kJerkFactor));
  }
  distance_ = L;
  v_peak_ = v;
  if (v >= v_full) {
    a_peak_ = a;
    t_ramp_ = kJerkFactor * a / j;
    t_hold_ = std::max(0.0, v / a - t_ramp_);
  } else {
    a_peak_ = std::sqrt(v * j / kJerkFactor);
    t_ramp_ = kJerkFactor * a_peak_ / j;
    t_hold_ = 0;
  }
  // The ramps gain a_p T_j/2 each: fix v_p = a_p (T_j + T_c) exactly, then the cruise.
  v_peak_ = a_peak_ * (t_ramp_ + t_hold_);
  t_acc_ = 2 * t_ramp_ + t_hold_;
  t_cruise_ = std::max(0.0, (L - v_peak_ * t_acc_) / v_peak_);
}

double MotionProfile::peak_jerk() const noexcept {
  return t_ramp_ > 0 ? kJerkFactor * a_peak_ / t_ramp_ : 0.0;
}

double MotionProfile::peak_snap() const noexcept {
  return t_ramp_ > 0 ? kSnapFactor * a_peak_ / (t_ramp_ * t_ramp_) : 0.0;
}

std::array<double, 5> MotionProfile::accelerating(double tau) const noexcept {
  const double a = a_peak_;
  const double T = t_ramp_;
  // The first half of the phase; the second is its point reflection about (T_a/2, v_p/2).
  auto first_half = [&](double t) -> std::array<double, 5> {
    if (t <= T) {
      const double u = t / T;
      return {a * T * T * sigma_int2(u), a * T * sigma_int1(u), a * sigma(u), a * sigma1(u) / T,
              a * sigma2(u) / (T * T)};
    }
    const double h = t - T;
    const double s1 = a * T * T * (5.0 / 36.0);
    const double v1 = 0.5 * a * T;
    return {s1 + v1 * h + 0.5 * a * h * h, v1 + a * h, a, 0.0, 0.0};
  };
  if (tau <= 0.5 * t_acc_) return first_half(tau);
  const double r = t_acc_ - tau;
  const auto m = first_half(r);
  const double d_acc = 0.5 * v_peak_ * t_acc_;
  return {d_acc - v_peak_ * r + m[0], v_peak_ - m[1], m[2], -m[3], m[4]};
}

std::array<double, 5> MotionProfile::at(double t) const noexcept {
  if (distance_ <= 0 || t <= 0) return {0, 0, 0, 0, 0};
  const double T = duration_s();
  if (t >= T) return {distance_, 0, 0, 0, 0};
  if (t <= t_acc_) return accelerating(t);
  if (t <= t_acc_ + t_cruise_)
    return {0.5 * v_peak_ * t_acc_ + v_peak_ * (t - t_acc_), v_peak_, 0, 0, 0};
  const auto m = accelerating(T - t);  // braking mirrors accelerating in time
  return {distance_ - m[0], m[1], -m[2], m[3], -m[4]};
}

// --- CartesianMove ----------------------------------------------------------------------------

CartesianJet CartesianMove::curve(double s) const noexcept {
  if (!arc) return {p_start_W + s * u_W, u_W, Vector3d::Zero(), Vector3d::Zero(), Vector3d::Zero()};
  const double r = radius_m;
  const double c = std::cos(s / r);
  const double n = std::sin(s / r);
  const Vector3d radial = c * u_W + n * w_W;    // centre → point
  const Vector3d tangent = -n * u_W + c * w_W;  // d radial / dφ
  return {centre_W + r * radial, tangent, -radial / r, -tangent / (r * r), radial / (r * r * r)};
}

// --- CartesianPath ----------------------------------------------------------------------------

namespace {

CartesianMove line_move(const Vector3d& from, const Vector3d& to, const config::MotionLimits& l,
                        double t0) {
  CartesianMove m;
  m.t_start_s = t0;
  const Vector3d d = to - from;
  const double L = d.norm();
  if (!(L > 1e-9))
    throw std::invalid_argument("trajectory path: a straight move from (" +
                                std::to_string(from.x()) + ", " + std::to_string(from.y()) + ", " +
                                std::to_string(from.z()) +
                                ") m ends where it starts (expected a length > 1 nm)");
  m.profile = MotionProfile(L, l.velocity_m_s, l.acceleration_m_s2, l.jerk_m_s3);
  m.p_start_W = from;
  m.p_end_W = to;
  m.u_W = d / L;
  return m;
}

}  // namespace

CartesianPath CartesianPath::from_spec(const config::TrajectorySpec& spec) {
  const auto& lim = spec.limits;
  require_positive(lim.velocity_m_s, "the speed limit [m/s]");
  require_positive(lim.acceleration_m_s2, "the acceleration limit [m/s^2]");
  require_positive(lim.jerk_m_s3, "the jerk limit [m/s^3]");
  auto check_rest = [](double r, const char* what) {
    if (!(std::isfinite(r) && r >= 0))
      throw std::invalid_argument(std::string("trajectory path: expected ") + what +
                                  " finite and >= 0 [s], found " + std::to_string(r));
  };
  check_rest(spec.rest_before_s, "rest_before_s");
  check_rest(spec.rest_after_s, "rest_after_s");

  CartesianPath path;
  path.limits_ = lim;
  double t = spec.rest_before_s;
  // Straight moves through points with a rest at each inner one.
  auto through = [&](const std::vector<Vector3d>& pts, double rest) {
    check_rest(rest, "the rest at each waypoint");
    path.p_start_W_ = pts.front();
    for (std::size_t i = 0; i + 1 < pts.size(); ++i) {
      if (i > 0) t += rest;
      path.moves_.push_back(line_move(pts[i], pts[i + 1], lim, t));
      t = path.moves_.back().t_end_s();
    }
  };

  std::visit(
      [&](const auto& p) {
        using T = std::decay_t<decltype(p)>;
        if constexpr (std::is_same_v<T, config::SquarePath>) {
          const Vector3d c = vec(p.centre_m);
          require_finite(c, "the square's centre");
          if (!(std::isfinite(p.side_m) && p.side_m > 0))
            throw std::invalid_argument(
                "trajectory path: expected the square's side_m > 0, found " +
                std::to_string(p.side_m));
          for (int s : p.start_corner)
            if (s != 1 && s != -1)
              throw std::invalid_argument(
                  "trajectory path: expected the square's start_corner signs to be ±1");
          const auto [eu, ev] = plane_axes(p.plane);
          const double h = 0.5 * p.side_m;
          double a = p.start_corner[0];
          double b = p.start_corner[1];
          std::vector<Vector3d> corners;
          for (int k = 0; k < 5; ++k) {
            corners.push_back(c + h * (a * eu + b * ev));
            const double a0 = a;
            // Quarter turn about the normal: ccw (a, b) → (−b, a), cw (a, b) → (b, −a).
            a = p.counter_clockwise ? -b : b;
            b = p.counter_clockwise ? a0 : -a0;
          }
          through(corners, p.corner_rest_s);
        } else if constexpr (std::is_same_v<T, config::LinePath>) {
          require_finite(vec(p.from_m), "the line's from_m");
          require_finite(vec(p.to_m), "the line's to_m");
          through({vec(p.from_m), vec(p.to_m)}, 0.0);
        } else if constexpr (std::is_same_v<T, config::PointsPath>) {
          if (p.points_m.size() < 2)
            throw std::invalid_argument("trajectory path: expected at least 2 waypoints, found " +
                                        std::to_string(p.points_m.size()));
          std::vector<Vector3d> pts;
          for (const auto& q : p.points_m) {
            pts.push_back(vec(q));
            require_finite(pts.back(), "waypoint " + std::to_string(pts.size()));
          }
          through(pts, p.rest_s);
        } else {
          static_assert(std::is_same_v<T, config::CirclePath>);
          const Vector3d c = vec(p.centre_m);
          require_finite(c, "the circle's centre");
          if (!(std::isfinite(p.radius_m) && p.radius_m > 1e-9))
            throw std::invalid_argument(
                "trajectory path: expected the circle's radius_m > 1 nm, found " +
                std::to_string(p.radius_m));
          if (!(std::isfinite(p.sweep_rad) && p.sweep_rad != 0) ||
              !std::isfinite(p.start_angle_rad))
            throw std::invalid_argument(
                "trajectory path: expected a finite non-zero sweep_rad and a finite "
                "start_angle_rad");
          const auto [eu, ev] = plane_axes(p.plane);
          const double th = p.start_angle_rad;
          const double dir = p.sweep_rad > 0 ? 1.0 : -1.0;
          CartesianMove m;
          m.t_start_s = t;
          m.arc = true;
          m.centre_W = c;
          m.radius_m = p.radius_m;
          m.u_W = std::cos(th) * eu + std::sin(th) * ev;
          m.w_W = dir * (-std::sin(th) * eu + std::cos(th) * ev);
          // Tangential limits that keep |a| = √(a_t² + (v²/r)²) <= a_max.
          const double a_t = lim.acceleration_m_s2 / std::numbers::sqrt2;
          const double v = std::min(lim.velocity_m_s, std::sqrt(a_t * p.radius_m));
          m.profile = MotionProfile(p.radius_m * std::abs(p.sweep_rad), v, a_t, lim.jerk_m_s3);
          m.p_start_W = c + p.radius_m * m.u_W;
          m.p_end_W = m.curve(m.profile.distance_m())[0];
          path.p_start_W_ = m.p_start_W;
          path.moves_.push_back(m);
          t = m.t_end_s();
        }
      },
      spec.path);
  path.duration_ = t + spec.rest_after_s;
  return path;
}

CartesianJet CartesianPath::at(double t) const noexcept {
  const CartesianJet rest_at_start{p_start_W_, Vector3d::Zero(), Vector3d::Zero(), Vector3d::Zero(),
                                   Vector3d::Zero()};
  if (moves_.empty() || t <= moves_.front().t_start_s) return rest_at_start;
  // The last move that has started (paths have a handful of moves).
  std::size_t k = 0;
  while (k + 1 < moves_.size() && t >= moves_[k + 1].t_start_s) ++k;
  const CartesianMove& m = moves_[k];
  if (t >= m.t_end_s())
    return {m.p_end_W, Vector3d::Zero(), Vector3d::Zero(), Vector3d::Zero(), Vector3d::Zero()};
  const auto s = m.profile.at(t - m.t_start_s);
  const CartesianJet c = m.curve(s[0]);
  const double v = s[1], a = s[2], j = s[3], n = s[4];
  return {c[0], c[1] * v, c[2] * v * v + c[1] * a, c[3] * v * v * v + 3 * c[2] * v * a + c[1] * j,
          c[4] * v * v * v * v + 6 * c[3] * v * v * a + c[2] * (3 * a * a + 4 * v * j) + c[1] * n};
}

std::vector<Vector3d> CartesianPath::waypoints() const {
  std::vector<Vector3d> w{p_start_W_};
  for (const auto& m : moves_) w.push_back(m.p_end_W);
  return w;
}

}  // namespace ilcan::model
