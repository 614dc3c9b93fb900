// Trajectory generation (issue 4): the motion profile against its own design equations and
// finite differences, the square's corners, rests and limits, the joint trajectory against
// forward kinematics and finite differences of q, the shipped trajectory files, and the
// refusals (joint limit, velocity limit, workspace) with their messages.
#include "ilcan/model/trajectory.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <iostream>
#include <numbers>
#include <random>

#include "ilcan/config/trajectory_config.hpp"
#include "ilcan/model/cartesian_path.hpp"
#include "ilcan/model/kinematics.hpp"
#include "model_test_util.hpp"

namespace ilcan::model {
namespace {

using testing::m16ib20;

// --- The timing profile ----------------------------------------------------------------------

TEST(TrajectoryProfile, SquareSideFollowsTheDesignEquations) {
  const MotionProfile p(0.1, 1.0, 12.5, 1500.0);
  const double T_j = 35.0 / 16.0 * 12.5 / 1500.0;  // ramp for the peak jerk 1500 m/s³
  EXPECT_NEAR(p.ramp_s(), T_j, 1e-15);
  EXPECT_DOUBLE_EQ(p.peak_velocity(), 1.0);  // the paper's 1 m/s is reached ...
  EXPECT_DOUBLE_EQ(p.peak_acceleration(), 12.5);
  EXPECT_NEAR(p.acceleration_phase_s(), 1.0 / 12.5 + T_j, 1e-15);  // ... after v/a + T_j
  // Accelerating covers v T_a / 2; the rest of the 10 cm is cruise at 1 m/s.
  EXPECT_NEAR(p.cruise_s(), 0.1 - p.acceleration_phase_s(), 1e-15);
  EXPECT_NEAR(p.duration_s(), 2 * (0.08 + T_j) + (0.1 - 0.08 - T_j), 1e-15);
  EXPECT_NEAR(p.peak_jerk(), 1500.0, 1e-9);
  const auto end = p.at(p.duration_s());
  EXPECT_EQ(end[0], 0.1);
  const auto mid = p.at(0.5 * p.duration_s());
  EXPECT_NEAR(mid[0], 0.05, 1e-15);  // symmetric
  EXPECT_NEAR(mid[1], 1.0, 1e-15);
  std::cout << "square side: " << p.duration_s() << " s, T_j " << p.ramp_s() << " s, cruise "
            << p.cruise_s() << " s, peak snap " << p.peak_snap() << " m/s^4\n";
}

TEST(TrajectoryProfile, ShortMovesNeverReachTheLimits) {
  // 1 mm with the paper's limits: neither 1 m/s nor 12.5 m/s² is reached; peak jerk is.
  const MotionProfile p(1e-3, 1.0, 12.5, 1500.0);
  EXPECT_LT(p.peak_velocity(), 1.0);
  EXPECT_LT(p.peak_acceleration(), 12.5);
  EXPECT_NEAR(p.peak_jerk(), 1500.0, 1e-9);
  EXPECT_NEAR(p.at(p.duration_s())[0], 1e-3, 1e-18);
  EXPECT_NEAR(p.peak_velocity() * p.acceleration_phase_s(), 1e-3, 1e-15);  // no cruise
}

TEST(TrajectoryProfile, SeededProfilesRespectLimitsAndDifferentiateConsistently) {
  auto g = testing::rng(500);
  auto logu = [&](double lo, double hi) {
    return std::exp(std::uniform_real_distribution<double>(std::log(lo), std::log(hi))(g));
  };
  const std::uint64_t n = std::max<std::uint64_t>(50, testing::cases() / 10);
  for (std::uint64_t c = 0; c < n; ++c) {
    const double L = logu(1e-4, 2.0), v = logu(0.05, 3.0), a = logu(0.5, 50), j = logu(50, 1e4);
    const MotionProfile p(L, v, a, j);
    SCOPED_TRACE("L " + std::to_string(L) + " v " + std::to_string(v) + " a " + std::to_string(a) +
                 " j " + std::to_string(j));
    const double T = p.duration_s();
    ASSERT_GT(T, 0);
    EXPECT_NEAR(p.at(T)[0], L, 1e-12 * L);
    std::array<double, 5> peak{};
    const int samples = 4000;
    for (int k = 0; k <= samples; ++k) {
      const auto s = p.at(T * k / samples);
      for (std::size_t d = 1; d < 4; ++d) peak[d] = std::max(peak[d], std::abs(s[d]));
      ASSERT_GE(s[1], 0.0);  // never backwards
    }
    EXPECT_LE(peak[1], v * (1 + 1e-12));
    EXPECT_LE(peak[2], a * (1 + 1e-12));
    EXPECT_LE(peak[3], j * (1 + 1e-9));
    // Each derivative is the central difference of the one before (5-point, step h = T_j/1e4:
    // error ≈ h⁴/30 · max|s⁽ᵈ⁺⁵⁾| where smooth, ≈ h² · (jump of s⁽⁶⁾ ≈ 840 a_p/T_j⁴) next to a
    // ramp end: ≲ 1e-7 of the derivative's peak either way).
    const double h = p.ramp_s() * 1e-4;
    const std::array<double, 4> scale{p.peak_velocity(), p.peak_acceleration(), p.peak_jerk(),
                                      p.peak_snap()};
    for (int k = 1; k < 200; ++k) {
      const double t = T * (k + 0.37) / 200;
      const auto m2 = p.at(t - 2 * h), m1 = p.at(t - h), p1 = p.at(t + h), p2 = p.at(t + 2 * h);
      const auto s = p.at(t);
      for (std::size_t d = 0; d < 4; ++d) {
        const double fd = (m2[d] - 8 * m1[d] + 8 * p1[d] - p2[d]) / (12 * h);
        ASSERT_NEAR(fd, s[d + 1], 1e-6 * scale[d]) << "derivative " << d + 1 << " at t " << t;
      }
      ASSERT_LE(std::abs(s[4]), p.peak_snap() * (1 + 1e-9));
    }
  }
}

// --- The Cartesian path ----------------------------------------------------------------------

TEST(TrajectoryPath, SquareCornersRestsAndLimits) {
  const config::TrajectorySpec spec = config::default_square();
  const CartesianPath path = CartesianPath::from_spec(spec);
  // Start at the (−y, −z) corner, counter-clockwise in (y, z): +y, +z, −y, −z.
  const std::vector<Vector3d> expected{{0.89, -0.05, 1.245},
                                       {0.89, 0.05, 1.245},
                                       {0.89, 0.05, 1.345},
                                       {0.89, -0.05, 1.345},
                                       {0.89, -0.05, 1.245}};
  const auto w = path.waypoints();
  ASSERT_EQ(w.size(), expected.size());
  for (std::size_t i = 0; i < w.size(); ++i)
    EXPECT_LE((w[i] - expected[i]).norm(), 1e-15) << "corner " << i;
  ASSERT_EQ(path.moves().size(), 4u);
  const double side = path.moves()[0].profile.duration_s();
  EXPECT_NEAR(path.duration_s(), 0.2 + 4 * side + 0.3, 1e-12);
  // At each corner: at the corner, at rest (the path stops there).
  for (std::size_t i = 0; i < 5; ++i) {
    const CartesianJet x = path.at(0.2 + static_cast<double>(i) * side);
    EXPECT_LE((x[0] - expected[i]).norm(), 1e-15) << "corner " << i;
    for (int d = 1; d < 5; ++d) EXPECT_LE(x[static_cast<std::size_t>(d)].norm(), 1e-9);
  }
  // Sampled at 10 µs: within the limits, in the plane x = 0.89, inside the square.
  double v_max = 0, a_max = 0, j_max = 0;
  for (double t = 0; t <= path.duration_s(); t += 1e-5) {
    const CartesianJet x = path.at(t);
    v_max = std::max(v_max, x[1].norm());
    a_max = std::max(a_max, x[2].norm());
    j_max = std::max(j_max, x[3].norm());
    ASSERT_NEAR(x[0].x(), 0.89, 1e-15);
    ASSERT_LE(std::abs(x[0].y()), 0.05 + 1e-15);
    ASSERT_LE(std::abs(x[0].z() - 1.295), 0.05 + 1e-12);
  }
  std::cout << "square: " << path.duration_s() << " s, peak v " << v_max << " m/s, a " << a_max
            << " m/s^2, jerk " << j_max << " m/s^3\n";
  EXPECT_LE(v_max, 1.0 + 1e-12);
  EXPECT_GT(v_max, 0.999);  // the paper's speed is reached
  EXPECT_LE(a_max, 12.5 * (1 + 1e-12));
  EXPECT_GT(a_max, 12.49);
  EXPECT_LE(j_max, 1500.0 * (1 + 1e-9));
  // The brief: 40+ simulations of this path, so ≈ 1.3 s.
  EXPECT_NEAR(path.duration_s(), 1.3, 0.02);
}

TEST(TrajectoryPath, CircleKeepsItsRadiusAndTheTotalAcceleration) {
  config::TrajectorySpec spec;
  config::CirclePath c;
  c.centre_m = {0.89, 0, 1.295};
  c.radius_m = 0.04;
  c.plane = config::Plane::kYZ;
  c.start_angle_rad = -std::numbers::pi / 2;
  c.sweep_rad = 2 * std::numbers::pi;
  spec.path = c;
  const CartesianPath path = CartesianPath::from_spec(spec);
  const Vector3d centre(0.89, 0, 1.295);
  EXPECT_LE((path.at(0)[0] - Vector3d(0.89, 0, 1.255)).norm(), 1e-15);
  EXPECT_LE((path.at(path.duration_s())[0] - path.at(0)[0]).norm(), 1e-12);  // closes
  double a_max = 0;
  for (double t = 0; t <= path.duration_s(); t += 1e-5) {
    const CartesianJet x = path.at(t);
    ASSERT_NEAR((x[0] - centre).norm(), 0.04, 1e-15);
    a_max = std::max(a_max, x[2].norm());
  }
  EXPECT_LE(a_max, 12.5 * (1 + 1e-12));
  // The starting direction is +y at the bottom (from u = y towards v = z).
  EXPECT_GT(path.at(0.25)[1].y(), 0);
}

TEST(TrajectoryPath, JetIsConsistentWithFiniteDifferences) {
  for (const char* file : {"square.yaml", "circle.yaml", "pick_place.yaml"}) {
    const auto spec =
        config::load_trajectory(testing::source_path(std::string("config/trajectories/") + file));
    const CartesianPath path = CartesianPath::from_spec(spec);
    auto g = testing::rng(501);
    const double h = 1e-5;
    for (int k = 0; k < 300; ++k) {
      const double t = std::uniform_real_distribution<double>(0, path.duration_s())(g);
      const auto m2 = path.at(t - 2 * h), m1 = path.at(t - h), p1 = path.at(t + h),
                 p2 = path.at(t + 2 * h), x = path.at(t);
      for (std::size_t d = 0; d < 4; ++d) {
        const Vector3d fd = (m2[d] - 8 * m1[d] + 8 * p1[d] - p2[d]) / (12 * h);
        // Scale: the derivative's peak over the path (1, 12.5, 1500, 3e5 for the square).
        const double scale = std::pow(300.0, static_cast<double>(d));
        ASSERT_LE((fd - x[d + 1]).norm(), 1e-5 * scale) << file << " d" << d + 1 << " t " << t;
      }
    }
  }
}

TEST(TrajectoryPath, DegenerateGeometryIsRefused) {
  config::TrajectorySpec spec;
  spec.path = config::LinePath{{0.9, 0, 1.3}, {0.9, 0, 1.3}};
  EXPECT_THROW((void)CartesianPath::from_spec(spec), std::invalid_argument);
  spec = config::default_square();
  spec.limits.jerk_m_s3 = 0;
  EXPECT_THROW((void)CartesianPath::from_spec(spec), std::invalid_argument);
  spec = config::default_square();
  spec.rest_before_s = -1;
  EXPECT_THROW((void)CartesianPath::from_spec(spec), std::invalid_argument);
}

// --- The joint trajectory --------------------------------------------------------------------

const JointTrajectory& square_1khz() {
  static const JointTrajectory t = make_trajectory(m16ib20(), config::default_square(), 1e-3);
  return t;
}

TEST(Trajectory, SquareMatchesForwardKinematicsAndTheGrid) {
  const RobotModel& m = m16ib20();
  ModelWorkspace ws(m);
  const JointTrajectory& tr = square_1khz();
  const CartesianPath path = CartesianPath::from_spec(config::default_square());
  EXPECT_EQ(tr.name, "square");
  EXPECT_EQ(tr.period_s, 1e-3);
  ASSERT_EQ(tr.samples(), static_cast<std::size_t>(std::ceil(path.duration_s() / 1e-3)) + 1);
  EXPECT_GE(tr.time_s(tr.samples() - 1), path.duration_s() - 1e-12);
  for (const auto& d : tr.derivative) ASSERT_EQ(d.cols(), tr.p_WE.cols());
  // Tool pointing down at the home TCP's orientation, starting at the first corner.
  EXPECT_LE((tr.X_WE_start.translation() - Vector3d(0.89, -0.05, 1.245)).norm(), 1e-15);
  // tool0's x axis is the flange normal (joint 6 turns about −x).
  EXPECT_LE((tr.X_WE_start.linear() * Vector3d::UnitX() + Vector3d::UnitZ()).norm(), 1e-12);
  double worst_p = 0, worst_r = 0, v_max = 0, a_max = 0;
  for (std::size_t j = 0; j < tr.samples(); ++j) {
    const auto c = static_cast<Eigen::Index>(j);
    const JointVector q = tr.q().col(c), qd = tr.qd().col(c), qdd = tr.qdd().col(c);
    const Isometry3d X = pose_WE(m, ws, q);
    worst_p = std::max(worst_p, (X.translation() - tr.p_WE.col(c)).norm());
    worst_r = std::max(worst_r,
                       Eigen::AngleAxisd(X.linear() * tr.X_WE_start.linear().transpose()).angle());
    EXPECT_LE((tr.p_WE.col(c) - path.at(tr.time_s(j))[0]).norm(), 1e-15);
    // The TCP motion the joints produce: ṗ = J q̇, p̈ = J q̈ + J̇ q̇, and ω = 0.
    const Jacobian J = jacobian_WE(m, ws, q);
    const Vector6 V = J * qd;
    const Vector6 A = J * qdd + jacobian_dot_qdot_WE(m, ws, q, qd);
    const CartesianJet x = path.at(tr.time_s(j));
    ASSERT_LE((V.head<3>() - x[1]).norm(), 1e-9);
    ASSERT_LE(V.tail<3>().norm(), 1e-9);
    ASSERT_LE((A.head<3>() - x[2]).norm(), 1e-8);
    ASSERT_LE(A.tail<3>().norm(), 1e-8);
    v_max = std::max(v_max, V.head<3>().norm());
    a_max = std::max(a_max, A.head<3>().norm());
  }
  std::cout << "square at 1 kHz: " << tr.samples() << " samples, FK error " << worst_p << " m, "
            << worst_r << " rad; TCP peak v " << v_max << " m/s, a " << a_max << " m/s^2\n";
  EXPECT_LE(worst_p, 1e-10);
  EXPECT_LE(worst_r, 1e-10);
  EXPECT_LE(v_max, 1.0 + 1e-9);
  EXPECT_LE(a_max, 12.5 + 1e-8);
}

TEST(Trajectory, SquareIsAtRestAtStartAndEndAndWithinJointLimits) {
  const RobotModel& m = m16ib20();
  const JointTrajectory& tr = square_1khz();
  const auto last = static_cast<Eigen::Index>(tr.samples() - 1);
  for (int d = 1; d <= 4; ++d) {
    // The first and last 0.2 s are rest (the 0.3 s after, too): every derivative is 0.
    EXPECT_LE(tr.derivative[static_cast<std::size_t>(d)].leftCols(150).cwiseAbs().maxCoeff(), 1e-9)
        << "derivative " << d;
    EXPECT_LE(tr.derivative[static_cast<std::size_t>(d)].col(last).cwiseAbs().maxCoeff(), 1e-9);
  }
  EXPECT_LE((tr.q().col(0) - tr.q().col(last)).norm(), 1e-10);  // the square closes
  for (int i = 0; i < kJoints; ++i) {
    const auto& l = m.limits()[static_cast<std::size_t>(i)];
    EXPECT_LE(tr.q().row(i).maxCoeff(), l.upper);
    EXPECT_GE(tr.q().row(i).minCoeff(), l.lower);
    EXPECT_LE(tr.qd().row(i).cwiseAbs().maxCoeff(), l.velocity);
  }
  // facts.md: J1 ≈ ±3° at the corners.
  EXPECT_NEAR(tr.q().row(0).cwiseAbs().maxCoeff(), std::atan2(0.05, 0.89), 1e-9);
}

// Central differences of a joint series with stride s samples, at column c.
JointVector diff1(const JointSeries& x, Eigen::Index c, Eigen::Index s, double H) {
  return (x.col(c + s) - x.col(c - s)) / (2 * H);
}
JointVector diff2(const JointSeries& x, Eigen::Index c, Eigen::Index s, double H) {
  return (x.col(c + s) - 2 * x.col(c) + x.col(c - s)) / (H * H);
}
JointVector diff3(const JointSeries& x, Eigen::Index c, Eigen::Index s, double H) {
  return (x.col(c + 2 * s) - 2 * x.col(c + s) + 2 * x.col(c - s) - x.col(c - 2 * s)) /
         (2 * H * H * H);
}
JointVector diff4(const JointSeries& x, Eigen::Index c, Eigen::Index s, double H) {
  return (x.col(c + 2 * s) - 4 * x.col(c + s) + 6 * x.col(c) - 4 * x.col(c - s) +
          x.col(c - 2 * s)) /
         (H * H * H * H);
}

TEST(Trajectory, DerivativesAgreeWithFiniteDifferencesOfQ) {
  // The square on a 0.1 ms grid. Tolerances are fractions of each derivative's peak |q⁽ᵏ⁾|,
  // from the differences' truncation error C H² max|q⁽ᵏ⁺²⁾| (C = 1/6, 1/12, 1/4, 1/6) plus
  // round-off ≈ (Σ|stencil weights|) ε_q / Hᵏ with ε_q ≈ 1e-13 rad (IK to 1e-12): the
  // profile's derivative ratios are max|q⁽ᵏ⁺¹⁾|/max|q⁽ᵏ⁾| ≲ 1e3 /s (ramp T_j = 18 ms), so
  //   q̇, q̈ from q      (H = 0.1 ms):  H²·1e6/6 ≈ 2e-3      → 1e-2 of the peak
  //   q⃛   from q      (H = 0.2 ms):  H²·1e6/4 = 1e-2, round-off 6e-13/(2H³) ≈ 4e-2 rad/s³
  //                                                           → 5e-2 of the peak
  //   q⁗   from q      (H = 0.4 ms):  H²·1e6/6 ≈ 3e-2, round-off 16e-13/H⁴ ≈ 60 rad/s⁴
  //                                                           → 1e-1 of the peak
  //   q⃛, q⁗ from q̈   (H = 0.1 ms, ε_q̈ ≈ 1e-10):   ≲ 2e-3  → 1e-2 of the peak
  // A wrong factor, sign or time shift in q⃛ or q⁗ is far outside these (a one-sample shift
  // alone is ≈ H·1e3 /s = 0.1 of the peak at H = 0.1 ms for the q̈-based checks).
  config::TrajectorySpec spec = config::default_square();
  spec.rest_before_s = 0.01;
  spec.rest_after_s = 0.01;
  const double T = 1e-4;
  const JointTrajectory tr = make_trajectory(m16ib20(), spec, T);
  const auto& q = tr.derivative;
  std::array<double, 5> peak{};
  for (std::size_t d = 0; d < 5; ++d) peak[d] = q[d].cwiseAbs().maxCoeff();
  std::cout << "joint derivative peaks: q̇ " << peak[1] << " rad/s, q̈ " << peak[2] << " rad/s², q⃛ "
            << peak[3] << " rad/s³, q⁗ " << peak[4] << " rad/s⁴\n";
  std::array<double, 7> worst{};  // relative to the peak
  const auto M = static_cast<Eigen::Index>(tr.samples());
  for (Eigen::Index c = 8; c < M - 8; ++c) {
    auto rel = [&](const JointVector& fd, std::size_t d) {
      return (fd - q[d].col(c)).cwiseAbs().maxCoeff() / peak[d];
    };
    worst[0] = std::max(worst[0], rel(diff1(q[0], c, 1, T), 1));
    worst[1] = std::max(worst[1], rel(diff2(q[0], c, 1, T), 2));
    worst[2] = std::max(worst[2], rel(diff3(q[0], c, 2, 2 * T), 3));
    worst[3] = std::max(worst[3], rel(diff4(q[0], c, 4, 4 * T), 4));
    worst[4] = std::max(worst[4], rel(diff1(q[2], c, 1, T), 3));
    worst[5] = std::max(worst[5], rel(diff2(q[2], c, 1, T), 4));
    worst[6] = std::max(worst[6], rel(diff1(q[3], c, 1, T), 4));
  }
  std::cout << "worst relative differences: q̇ " << worst[0] << ", q̈ " << worst[1] << ", q⃛ "
            << worst[2] << ", q⁗ " << worst[3] << " (from q); q⃛ " << worst[4] << ", q⁗ " << worst[5]
            << " (from q̈); q⁗ " << worst[6] << " (from q⃛)\n";
  EXPECT_LE(worst[0], 1e-2);
  EXPECT_LE(worst[1], 1e-2);
  EXPECT_LE(worst[2], 5e-2);
  EXPECT_LE(worst[3], 1e-1);
  EXPECT_LE(worst[4], 1e-2);
  EXPECT_LE(worst[5], 1e-2);
  EXPECT_LE(worst[6], 1e-2);
}

TEST(Trajectory, HigherDerivativesDoNotDependOnTheStencilStep) {
  // q⃛, q⁗ come from a 5-point stencil of q̈ with step h (20 µs); its truncation error is
  // O(h⁴), so halving h changes them by ≈ 15/16 of that error: the difference bounds it.
  const RobotModel& m = m16ib20();
  ModelWorkspace ws(m);
  const config::TrajectorySpec spec = config::default_square();
  const CartesianPath path = CartesianPath::from_spec(spec);
  JointVector seed;
  for (int i = 0; i < kJoints; ++i) seed(i) = spec.seed_posture_rad[static_cast<std::size_t>(i)];
  const Matrix3d R_WE = pose_WE(m, ws, seed).linear();
  TrajectoryOptions fine;
  fine.derivative_step_s = 1e-5;
  const JointTrajectory b = make_trajectory(m, path, R_WE, seed, 1e-3, "fine", fine);
  const JointTrajectory& a = square_1khz();
  for (std::size_t d : {3u, 4u}) {
    const double peak = a.derivative[d].cwiseAbs().maxCoeff();
    const double diff = (a.derivative[d] - b.derivative[d]).cwiseAbs().maxCoeff();
    std::cout << "derivative " << d << ": h = 20 us vs 10 us differ by " << diff / peak
              << " of the peak\n";
    EXPECT_LE(diff, 1e-5 * peak) << "derivative " << d;
  }
  // q, q̇, q̈ do not use the stencil.
  for (std::size_t d : {0u, 1u, 2u}) EXPECT_EQ((a.derivative[d] - b.derivative[d]).norm(), 0.0);
}

TEST(Trajectory, ShippedFilesProduceTrajectories) {
  const RobotModel& m = m16ib20();
  for (const char* file : {"square.yaml", "circle.yaml", "pick_place.yaml"}) {
    const auto spec =
        config::load_trajectory(testing::source_path(std::string("config/trajectories/") + file));
    const JointTrajectory tr = make_trajectory(m, spec, 1e-3);
    EXPECT_EQ(tr.name, spec.name);
    EXPECT_GT(tr.samples(), 500u) << file;
    for (const auto& d : tr.derivative) EXPECT_TRUE(d.allFinite()) << file;
  }
  // square.yaml is the built-in default, sample for sample.
  const JointTrajectory a = make_trajectory(
      m, config::load_trajectory(testing::source_path("config/trajectories/square.yaml")), 1e-3);
  const JointTrajectory& b = square_1khz();
  ASSERT_EQ(a.samples(), b.samples());
  for (std::size_t d = 0; d < 5; ++d)
    EXPECT_EQ((a.derivative[d] - b.derivative[d]).cwiseAbs().maxCoeff(), 0.0);
}

// --- Refusals --------------------------------------------------------------------------------

std::string refusal(const config::TrajectorySpec& spec, double period_s = 1e-3) {
  try {
    (void)make_trajectory(m16ib20(), spec, period_s);
  } catch (const TrajectoryError& e) {
    std::cout << "refused: " << e.what() << "\n";
    return e.what();
  }
  return "(no error)";
}

// A line around the base at radius 0.89 m (tool down), from angle a0 to a1 [rad].
config::TrajectorySpec arc_line(double a0, double a1, double v) {
  config::TrajectorySpec spec;
  spec.name = "probe";
  spec.seed_posture_rad = {a0, 0, 0, 0, -std::numbers::pi / 2, 0};
  spec.path = config::LinePath{{0.89 * std::cos(a0), 0.89 * std::sin(a0), 1.295},
                               {0.89 * std::cos(a1), 0.89 * std::sin(a1), 1.295}};
  spec.limits.velocity_m_s = v;
  spec.limits.acceleration_m_s2 = 50;
  spec.limits.jerk_m_s3 = 5000;
  spec.rest_before_s = 0.01;
  spec.rest_after_s = 0.01;
  return spec;
}

TEST(Trajectory, RefusesAJointPositionLimitNamingJointTimeAndLimit) {
  // Joint 1 is limited to ±2.9671 rad (URDF); the line ends at 3.0 rad.
  const std::string e = refusal(arc_line(2.9, 3.0, 0.5));
  EXPECT_NE(e.find("trajectory 'probe' at t = "), std::string::npos) << e;
  EXPECT_NE(e.find("joint 1 (joint_1)"), std::string::npos) << e;
  EXPECT_NE(e.find("position limits [-2.9671, 2.9671] rad"), std::string::npos) << e;
  // The sample time is where q1 crosses 2.9671: after the start, before the end.
  const double t = std::stod(e.substr(e.find("t = ") + 4));
  EXPECT_GT(t, 0.01);
  EXPECT_LT(t, 0.5);
  // The same line stopping short of the limit is fine.
  EXPECT_EQ(refusal(arc_line(2.9, 2.95, 0.5)), "(no error)");
}

TEST(Trajectory, RefusesAJointVelocityLimitNamingJointTimeAndLimit) {
  // 4 m/s at 0.89 m from the base axis needs ≈ 4.5 rad/s of joint 1 (limit 2.8798 rad/s).
  const std::string e = refusal(arc_line(-0.4, 0.4, 4.0));
  EXPECT_NE(e.find("at t = "), std::string::npos) << e;
  EXPECT_NE(e.find("joint 1 (joint_1) velocity"), std::string::npos) << e;
  EXPECT_NE(e.find("exceeds its limit 2.8798 rad/s"), std::string::npos) << e;
  EXPECT_EQ(refusal(arc_line(-0.4, 0.4, 2.0)), "(no error)");  // 2.25 rad/s is fine
}

TEST(Trajectory, RefusesATargetOutsideTheWorkspace) {
  config::TrajectorySpec spec = config::default_square();
  spec.name = "far";
  spec.path = config::LinePath{{2.5, 0, 1.3}, {2.6, 0, 1.3}};
  const std::string e = refusal(spec);
  EXPECT_NE(e.find("trajectory 'far' at t = 0.0000 s (sample 0)"), std::string::npos) << e;
  EXPECT_NE(e.find("(2.5000, 0.0000, 1.3000) m"), std::string::npos) << e;
  EXPECT_NE(e.find("out of reach"), std::string::npos) << e;

  // Leaving the workspace during the motion: refused at a sample after the start (the arm
  // stretches out, so a joint speed, the singularity or the IK gives out first).
  spec.path = config::LinePath{{0.89, 0, 1.295}, {1.95, 0, 1.295}};
  spec.limits.velocity_m_s = 0.5;
  const std::string e2 = refusal(spec);
  EXPECT_NE(e2.find("trajectory 'far' at t = "), std::string::npos) << e2;
  EXPECT_TRUE(e2.find("out of reach") != std::string::npos ||
              e2.find("singularity") != std::string::npos ||
              e2.find("velocity") != std::string::npos)
      << e2;
  EXPECT_GT(std::stod(e2.substr(e2.find("t = ") + 4)), 0.2) << e2;
}

TEST(Trajectory, RefusesBadPeriodsAndSpecs) {
  EXPECT_NE(refusal(config::default_square(), 0.0).find("sample period"), std::string::npos);
  EXPECT_NE(refusal(config::default_square(), std::nan("")).find("sample period"),
            std::string::npos);
  config::TrajectorySpec spec = config::default_square();
  spec.limits.velocity_m_s = -1;
  const std::string e = refusal(spec);
  EXPECT_NE(e.find("trajectory 'square' (<built-in>)"), std::string::npos) << e;
  EXPECT_NE(e.find("speed limit"), std::string::npos) << e;
  // TrajectoryError is a std::invalid_argument.
  EXPECT_THROW((void)make_trajectory(m16ib20(), spec, 1e-3), std::invalid_argument);
}

}  // namespace
}  // namespace ilcan::model
