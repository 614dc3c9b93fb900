// Inverse differential kinematics of eq. (39)–(41): the constraint A q̈ = b holds exactly, the
// solution is the minimum-norm correction of the desired acceleration (against every other
// feasible point and against a pseudo-inverse from a different decomposition), the damping
// engages only near singularity, and eq. (41) inverts the ideal accelerometer.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <random>

#include "../model/model_test_util.hpp"
#include "ilcan/estimation/inverse_differential_kinematics.hpp"
#include "ilcan/model/kinematics.hpp"

namespace ilcan::estimation {
namespace {

namespace mt = model::testing;
using model::JointVector;
using model::TranslationalJacobian;
using model::Vector3d;

TEST(Idk, ConstraintHoldsExactlyAndCorrectionIsMinimumNorm) {
  const model::RobotModel& m = mt::m16ib20();
  model::ModelWorkspace ws(m);
  auto g = mt::rng(31);
  std::normal_distribution<double> n(0, 1);
  std::size_t checked = 0;
  double worst_constraint = 0;
  double worst_pinv = 0;
  for (std::uint64_t c = 0; c < mt::cases(); ++c) {
    const JointVector q = mt::random_q(m, g);
    const TranslationalJacobian A = model::jacobian_WS(m, ws, q).topRows<3>();
    const Vector3d b(5 * n(g), 5 * n(g), 5 * n(g));
    const JointVector d = mt::random_vec(g, 10.0);
    const IdkStep s = min_norm_acceleration(A, b, d);
    if (s.damping > 0) continue;  // near-singular postures are the damping test's
    ++checked;
    worst_constraint = std::max(worst_constraint, (A * s.qdd - b).norm() / (1 + b.norm()));
    // Pseudo-inverse by complete orthogonal decomposition (not the normal equations).
    const JointVector ref = d + A.completeOrthogonalDecomposition().solve(Vector3d(b - A * d));
    worst_pinv = std::max(worst_pinv, (s.qdd - ref).norm() / (1 + ref.norm()));
    // Every other feasible point, qdd + (null-space direction), is farther from d.
    const Eigen::Matrix<double, 6, 6> P_null =
        Eigen::Matrix<double, 6, 6>::Identity() - A.completeOrthogonalDecomposition().pseudoInverse() * A;
    for (int k = 0; k < 5; ++k) {
      const JointVector other = s.qdd + P_null * mt::random_vec(g, 1.0);
      ASSERT_LT((A * other - b).norm(), 1e-8 * (1 + b.norm()));
      EXPECT_GE((other - d).squaredNorm(), (s.qdd - d).squaredNorm() - 1e-9);
    }
    EXPECT_GE(s.condition_number, 1.0);
  }
  EXPECT_GT(checked, mt::cases() / 2);
  EXPECT_LT(worst_constraint, 1e-9);
  EXPECT_LT(worst_pinv, 1e-9);
}

TEST(Idk, DampsNearSingularityAndStaysFinite) {
  auto g = mt::rng(32);
  TranslationalJacobian A = TranslationalJacobian::Random();
  A.row(2) = 0.3 * A.row(0) - 0.7 * A.row(1);  // rank 2: exactly singular
  const Vector3d b(1, 2, 3);
  const JointVector d = mt::random_vec(g, 1.0);
  const IdkStep singular = min_norm_acceleration(A, b, d);
  EXPECT_TRUE(singular.qdd.allFinite());
  EXPECT_GT(singular.damping, 0.019);
  EXPECT_GT(singular.condition_number, 1e12);
  // Slightly off singular: damped, finite, bounded by the damping.
  A.row(2) += 1e-6 * TranslationalJacobian::Random().row(0);
  const IdkStep near = min_norm_acceleration(A, b, d);
  EXPECT_TRUE(near.qdd.allFinite());
  EXPECT_GT(near.damping, 0);
  EXPECT_LT((near.qdd - d).norm(), 1e3);
  // A well-conditioned A is not damped.
  const TranslationalJacobian W = TranslationalJacobian::Identity();
  EXPECT_EQ(min_norm_acceleration(W, b, d).damping, 0.0);
  EXPECT_DOUBLE_EQ(min_norm_acceleration(W, b, d).condition_number, 1.0);
}

TEST(Idk, Eq41InvertsTheIdealAccelerometer) {
  const model::RobotModel& m = mt::m16ib20();
  model::ModelWorkspace ws(m);
  auto g = mt::rng(33);
  double worst = 0;
  for (std::uint64_t c = 0; c < mt::cases(); ++c) {
    const JointVector q = mt::random_q(m, g);
    const JointVector qd = mt::random_vec(g, 1.0);
    const JointVector qdd = mt::random_vec(g, 5.0);
    const Vector3d f_S = model::specific_force_S(m, ws, q, qd, qdd);
    const Vector3d p_dd = model::acceleration_WS(m, ws, q, qd, qdd);
    const Vector3d est = acceleration_W_from_imu(model::pose_WS(m, ws, q).linear(), f_S);
    worst = std::max(worst, (est - p_dd).norm());
  }
  EXPECT_LT(worst, 1e-10);
}

TEST(Idk, RunWithExactRoughStatesReproducesTheMotion) {
  // q(t) smooth; rough = truth, f_S ideal: eq. (39) meets the accelerometer exactly and the
  // integrated velocity (37) stays on the true one.
  const model::RobotModel& m = mt::m16ib20();
  model::ModelWorkspace ws(m);
  const double dt = 1e-3;
  const int n = 2000;
  model::JointSeries q(model::kJoints, n), qd(model::kJoints, n), qdd(model::kJoints, n);
  model::PointSeries f_S(3, n);
  JointVector q0;
  q0 << 0.1, 0.2, -0.1, 0.3, -1.4, 0.2;
  for (int j = 0; j < n; ++j) {
    const double t = j * dt;
    for (int i = 0; i < model::kJoints; ++i) {
      const double w = 2 * std::numbers::pi * (0.5 + 0.3 * i);
      const double a = 0.2 / (1 + i);
      q(i, j) = q0(i) + a * std::sin(w * t);
      qd(i, j) = a * w * std::cos(w * t);
      qdd(i, j) = -a * w * w * std::sin(w * t);
    }
    f_S.col(j) = model::specific_force_S(m, ws, q.col(j), qd.col(j), qdd.col(j));
  }
  const IdkResult r = inverse_differential_kinematics(m, ws, dt, q, qd, f_S);
  double worst_c = 0;
  for (int j = 0; j < n; ++j) {
    const model::ImuKinematics k = model::imu_kinematics(m, ws, q.col(j), qd.col(j));
    worst_c = std::max(worst_c, (k.Jbar_WS() * (r.qdd_l.col(j) - qdd.col(j))).norm());
  }
  EXPECT_LT(worst_c, 1e-9);
  EXPECT_LT((r.qd_l - qd).cwiseAbs().maxCoeff(), 0.01);
  EXPECT_LT((r.qdd_l - qdd).rightCols(n - 2).cwiseAbs().maxCoeff(), 0.05);
  EXPECT_DOUBLE_EQ(r.max_condition_number, r.condition_number.maxCoeff());
  EXPECT_EQ(r.damped_samples, 0u);
  // The literal increment of eq. (38) gives the same constrained part.
  IdkOptions literal;
  literal.literal_increment = true;
  const IdkResult l = inverse_differential_kinematics(m, ws, dt, q, qd, f_S, literal);
  for (int j = 0; j < n; j += 97) {
    const model::ImuKinematics k = model::imu_kinematics(m, ws, q.col(j), qd.col(j));
    EXPECT_LT((k.Jbar_WS() * (l.qdd_l.col(j) - r.qdd_l.col(j))).norm(), 1e-9);
  }
}

TEST(Idk, GyroscopeFixesTheDirectionsTheAccelerometerLeavesFree) {
  const model::RobotModel& m = mt::m16ib20();
  model::ModelWorkspace ws(m);
  const double dt = 1e-3;
  const int n = 1000;
  model::JointSeries q(model::kJoints, n), qd(model::kJoints, n), qdd(model::kJoints, n);
  model::PointSeries f_S(3, n), w_S(3, n);
  JointVector q0;
  q0 << 0.1, 0.2, -0.1, 0.3, -1.4, 0.2;
  for (int j = 0; j < n; ++j) {
    const double t = j * dt;
    for (int i = 0; i < model::kJoints; ++i) {
      const double w = 2 * std::numbers::pi * (0.5 + 0.3 * i);
      const double a = 0.2 / (1 + i);
      q(i, j) = q0(i) + a * std::sin(w * t);
      qd(i, j) = a * w * std::cos(w * t);
      qdd(i, j) = -a * w * w * std::sin(w * t);
    }
    f_S.col(j) = model::specific_force_S(m, ws, q.col(j), qd.col(j), qdd.col(j));
    w_S.col(j) = model::angular_velocity_S(m, ws, q.col(j), qd.col(j));
  }
  // A rough velocity off by 0.5 rad/s noise: the accelerometer-only IDK copies its derivative
  // into the free directions, the gyro-aided one follows the true velocity.
  std::mt19937_64 g(7);
  std::normal_distribution<double> nz(0, 0.5);
  model::JointSeries qd_noisy = qd;
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < model::kJoints; ++i) qd_noisy(i, j) += nz(g);
  IdkOptions paper;
  paper.use_gyroscope = false;
  const IdkResult a = inverse_differential_kinematics(m, ws, dt, q, qd_noisy, f_S, w_S, paper);
  IdkOptions gyro;
  gyro.use_gyroscope = true;
  const IdkResult r = inverse_differential_kinematics(m, ws, dt, q, qd_noisy, f_S, w_S, gyro);
  EXPECT_EQ(r.damped_samples, 0u);
  for (int j = 0; j < n; j += 37) {
    const model::ImuKinematics k = model::imu_kinematics(m, ws, q.col(j), qd_noisy.col(j));
    EXPECT_LT((k.Jbar_WS() * (r.qdd_l.col(j) - a.qdd_l.col(j))).norm(), 1e-8);  // eq. (40) kept
    EXPECT_LT((k.J_WS.bottomRows<3>() * r.qd_l.col(j) - k.R_WS() * w_S.col(j)).norm(), 1e-9);
  }
  // (The translational part still integrates b_j, whose J̄̇q̇ uses the noisy rough velocity as
  // eq. (40) does, so q̂̇_l is not exact in those directions.)
  // Without w_S the gyro option has nothing to fuse: the paper's form.
  const IdkResult none =
      inverse_differential_kinematics(m, ws, dt, q, qd_noisy, f_S, model::PointSeries(3, 0), gyro);
  EXPECT_LT((none.qdd_l - a.qdd_l).cwiseAbs().maxCoeff(), 1e-12);
}

}  // namespace
}  // namespace ilcan::estimation
