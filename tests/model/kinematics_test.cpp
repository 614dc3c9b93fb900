// Jacobians and J̇q̇ of the tool and IMU frames against finite differences of forward
// kinematics over seeded random postures and velocities; the IMU readings at rest.
#include "ilcan/model/kinematics.hpp"

#include <gtest/gtest.h>

#include <numbers>

#include "model_test_util.hpp"

namespace ilcan::model {
namespace {

using testing::m16ib20;

// Central-difference Jacobian of a pose function: [∂p/∂q; ω per unit q̇_i].
template <class Pose>
Jacobian jacobian_fd(Pose pose, const JointVector& q, double h) {
  Jacobian J;
  for (int i = 0; i < kJoints; ++i) {
    JointVector dq = JointVector::Zero();
    dq(i) = h;
    const Isometry3d Xp = pose(q + dq);
    const Isometry3d Xm = pose(q - dq);
    J.col(i).head<3>() = (Xp.translation() - Xm.translation()) / (2 * h);
    J.col(i).tail<3>() = testing::omega_fd(Xp.linear(), Xm.linear(), h);
  }
  return J;
}

// p̈ along q(t) = q + q̇ t + ½ q̈ t² at t = 0, by a second central difference.
template <class Pose>
Vector3d acceleration_fd(Pose pose, const JointVector& q, const JointVector& qd,
                         const JointVector& qdd, double h) {
  // Returns a Vector3d, not translation()'s expression into a destroyed temporary.
  auto at = [&](double t) -> Vector3d {
    return pose(q + qd * t + 0.5 * qdd * t * t).translation();
  };
  return (at(h) - 2 * at(0) + at(-h)) / (h * h);
}

class Kinematics : public ::testing::TestWithParam<bool> {  // false: tool E, true: IMU S
 protected:
  const RobotModel& m = m16ib20();
  ModelWorkspace ws{m};
  bool imu() const { return GetParam(); }
  Isometry3d pose(const JointVector& q) { return imu() ? pose_WS(m, ws, q) : pose_WE(m, ws, q); }
  Jacobian jac(const JointVector& q) {
    return imu() ? jacobian_WS(m, ws, q) : jacobian_WE(m, ws, q);
  }
  Vector6 jdq(const JointVector& q, const JointVector& qd) {
    return imu() ? jacobian_dot_qdot_WS(m, ws, q, qd) : jacobian_dot_qdot_WE(m, ws, q, qd);
  }
};

TEST_P(Kinematics, JacobianMatchesFiniteDifferencesOfFk) {
  auto g = testing::rng(10 + (imu() ? 1 : 0));
  double worst = 0;
  for (std::uint64_t c = 0; c < testing::cases(); ++c) {
    const JointVector q = testing::random_q(m, g);
    const Jacobian J = jac(q);
    const Jacobian J_fd = jacobian_fd([&](const JointVector& x) { return pose(x); }, q, 1e-6);
    worst = std::max(worst, (J - J_fd).cwiseAbs().maxCoeff());
    ASSERT_LT((J - J_fd).cwiseAbs().maxCoeff(), 1e-8) << "q " << q.transpose();
  }
  RecordProperty("worst_abs_error", std::to_string(worst));
}

TEST_P(Kinematics, JdotQdotMatchesSecondDifferencesOfFk) {
  auto g = testing::rng(20 + (imu() ? 1 : 0));
  for (std::uint64_t c = 0; c < testing::cases(); ++c) {
    const JointVector q = testing::random_q(m, g);
    const JointVector qd = testing::random_vec(g, 3.0);
    const Vector6 a = jdq(q, qd);
    const double h = 1e-4;
    // Translational: the point's acceleration with q̈ = 0.
    const Vector3d p_dd = acceleration_fd([&](const JointVector& x) { return pose(x); }, q, qd,
                                          JointVector::Zero(), h);
    const double scale = std::max(1.0, p_dd.norm());
    ASSERT_LT((a.head<3>() - p_dd).norm(), 1e-5 * scale) << "q " << q.transpose();
    // Rotational: d/dt (J_ω(q(t)) q̇).
    const Jacobian Jp = jac(q + qd * h);
    const Jacobian Jm = jac(q - qd * h);
    const Vector3d alpha = (Jp.bottomRows<3>() - Jm.bottomRows<3>()) * qd / (2 * h);
    ASSERT_LT((a.tail<3>() - alpha).norm(), 1e-5 * std::max(1.0, alpha.norm()));
  }
}

INSTANTIATE_TEST_SUITE_P(ToolAndImu, Kinematics, ::testing::Values(false, true),
                         [](const auto& p) { return p.param ? "Imu" : "Tool"; });

TEST(ImuKinematics, AccelerationMatchesFkAlongACurvedPath) {
  const RobotModel& m = m16ib20();
  ModelWorkspace ws(m);
  auto g = testing::rng(30);
  for (std::uint64_t c = 0; c < testing::cases(); ++c) {
    const JointVector q = testing::random_q(m, g);
    const JointVector qd = testing::random_vec(g, 2.0);
    const JointVector qdd = testing::random_vec(g, 20.0);
    const Vector3d a = acceleration_WS(m, ws, q, qd, qdd);
    const Vector3d a_fd =
        acceleration_fd([&](const JointVector& x) { return pose_WS(m, ws, x); }, q, qd, qdd, 1e-4);
    ASSERT_LT((a - a_fd).norm(), 1e-5 * std::max(1.0, a_fd.norm()));
  }
}

TEST(ImuKinematics, OnePassEqualsTheSingleCalls) {
  const RobotModel& m = m16ib20();
  ModelWorkspace ws(m);
  auto g = testing::rng(31);
  for (int c = 0; c < 50; ++c) {
    const JointVector q = testing::random_q(m, g);
    const JointVector qd = testing::random_vec(g, 2.0);
    const ImuKinematics k = imu_kinematics(m, ws, q, qd);
    EXPECT_LT((k.X_WS.matrix() - pose_WS(m, ws, q).matrix()).norm(), 1e-14);
    EXPECT_LT((k.J_WS - jacobian_WS(m, ws, q)).norm(), 1e-14);
    EXPECT_LT((k.Jdot_qdot_WS - jacobian_dot_qdot_WS(m, ws, q, qd)).norm(), 1e-12);
    EXPECT_LT((k.Jbar_WS() - k.J_WS.topRows<3>()).norm(), 0.0 + 1e-300);
    EXPECT_LT((k.v_WS - k.J_WS.topRows<3>() * qd).norm(), 1e-14);
    EXPECT_LT((k.w_WS - jacobian_WE(m, ws, q).bottomRows<3>() * qd).norm(), 1e-14);
    // The tool and the sensor share one rigid body: the same angular velocity and Jacobian rows.
    EXPECT_LT((k.J_WS.bottomRows<3>() - jacobian_WE(m, ws, q).bottomRows<3>()).norm(), 1e-14);
    EXPECT_LT((angular_velocity_S(m, ws, q, qd) - k.R_WS().transpose() * k.w_WS).norm(), 1e-14);
  }
}

TEST(ImuKinematics, AccelerometerAtRestReadsGravityUp) {
  const RobotModel& m = m16ib20();
  ModelWorkspace ws(m);
  const JointVector zero = JointVector::Zero();
  JointVector q = zero;
  q(4) = -std::numbers::pi / 2;  // tool (and S, unrotated) x axis down
  const Vector3d f = specific_force_S(m, ws, q, zero, zero);
  EXPECT_LT((f - Vector3d(-kStandardGravity, 0, 0)).norm(), 1e-12);
  // Eq. (41) inverted back: p̈ = R_a f_a + g = 0 at rest, anywhere.
  auto g = testing::rng(32);
  for (int c = 0; c < 100; ++c) {
    const JointVector qr = testing::random_q(m, g);
    const Vector3d fr = specific_force_S(m, ws, qr, zero, zero);
    EXPECT_LT((pose_WS(m, ws, qr).linear() * fr + gravity_W()).norm(), 1e-12);
    EXPECT_NEAR(fr.norm(), kStandardGravity, 1e-12);
  }
}

}  // namespace
}  // namespace ilcan::model
