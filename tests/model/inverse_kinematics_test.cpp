// Inverse kinematics of the tool frame: FK(IK(x)) = x over seeded random postures, the home
// pose, unreachable targets, the pose error's definition, and the warm-start iteration count
// along the paper's square.
#include "ilcan/model/inverse_kinematics.hpp"

#include <gtest/gtest.h>

#include <Eigen/SVD>
#include <cmath>
#include <iostream>
#include <numbers>

#include "ilcan/config/trajectory_config.hpp"
#include "ilcan/model/cartesian_path.hpp"
#include "ilcan/model/kinematics.hpp"
#include "model_test_util.hpp"

namespace ilcan::model {
namespace {

using testing::m16ib20;

JointVector home() {
  JointVector q = JointVector::Zero();
  q(4) = -std::numbers::pi / 2;
  return q;
}

TEST(InverseKinematics, PoseErrorIsPositionAndRotationVector) {
  Isometry3d A = Isometry3d::Identity();
  A.translation() = Vector3d(1, 2, 3);
  EXPECT_EQ(pose_error(A, A).norm(), 0.0);
  Isometry3d B = A;
  B.translation() += Vector3d(0.1, -0.2, 0.3);
  B.linear() = Eigen::AngleAxisd(0.3, Vector3d(0, 0, 1)).toRotationMatrix();
  const Vector6 e = pose_error(B, A);  // target B, current A
  EXPECT_NEAR((e.head<3>() - Vector3d(0.1, -0.2, 0.3)).norm(), 0.0, 1e-15);
  EXPECT_NEAR((e.tail<3>() - Vector3d(0, 0, 0.3)).norm(), 0.0, 1e-15);
}

TEST(InverseKinematics, RoundTripFromPerturbedSeeds) {
  const RobotModel& m = m16ib20();
  ModelWorkspace ws(m);
  auto g = testing::rng(400);
  std::uniform_real_distribution<double> noise(-0.1, 0.1);
  double worst_p = 0, worst_r = 0;
  int worst_iterations = 0;
  std::uint64_t tried = 0;
  for (std::uint64_t c = 0; c < testing::cases(); ++c) {
    const JointVector q = testing::random_q(m, g);
    JointVector seed = q;
    for (int i = 0; i < kJoints; ++i) seed(i) += noise(g);
    // Within 0.1 rad of a singularity the answer may legitimately be another branch; the
    // oracle below is FK of the answer, so only the round trip matters.
    const double sigma =
        Eigen::JacobiSVD<Jacobian>(jacobian_WE(m, ws, q)).singularValues()(kJoints - 1);
    if (sigma < 1e-2) continue;
    ++tried;
    const Isometry3d X = pose_WE(m, ws, q);
    const IkResult r = solve_ik(m, ws, X, seed);
    ASSERT_TRUE(r.converged) << "case " << c << " q = " << q.transpose() << " residual "
                             << r.position_error_m << " m";
    // The oracle: forward kinematics of the answer, recomputed here.
    const Vector6 e = pose_error(X, pose_WE(m, ws, r.q));
    worst_p = std::max(worst_p, e.head<3>().norm());
    worst_r = std::max(worst_r, e.tail<3>().norm());
    worst_iterations = std::max(worst_iterations, r.iterations);
  }
  std::cout << "IK round trip over " << tried << " postures: worst " << worst_p << " m, " << worst_r
            << " rad, " << worst_iterations << " iterations\n";
  EXPECT_GT(tried, testing::cases() / 2);
  EXPECT_LE(worst_p, 1e-10);
  EXPECT_LE(worst_r, 1e-10);
}

TEST(InverseKinematics, FindsTheHomeToolPoseFromZero) {
  const RobotModel& m = m16ib20();
  ModelWorkspace ws(m);
  Isometry3d X = pose_WE(m, ws, home());
  ASSERT_NEAR((X.translation() - Vector3d(0.89, 0, 1.295)).norm(), 0.0, 1e-12);  // facts.md
  const IkResult r = solve_ik(m, ws, X, JointVector::Zero());
  ASSERT_TRUE(r.converged);
  EXPECT_LE((r.q - home()).norm(), 1e-9);  // the nearest solution is home itself
  EXPECT_LE(r.position_error_m, 1e-12);
}

TEST(InverseKinematics, UnreachableTargetIsNotConverged) {
  const RobotModel& m = m16ib20();
  ModelWorkspace ws(m);
  Isometry3d X = pose_WE(m, ws, home());
  X.translation() = Vector3d(3.0, 0.0, 1.0);  // reach is ≈ 1.9 m from the base axis
  const IkResult r = solve_ik(m, ws, X, home());
  EXPECT_FALSE(r.converged);
  EXPECT_TRUE(r.q.allFinite());
  EXPECT_GT(r.position_error_m, 0.5);
  EXPECT_LE(r.iterations, IkOptions{}.max_iterations);
}

TEST(InverseKinematics, WarmStartAlongTheSquareNeedsFewIterations) {
  const RobotModel& m = m16ib20();
  ModelWorkspace ws(m);
  const CartesianPath path = CartesianPath::from_spec(config::default_square());
  Isometry3d X = pose_WE(m, ws, home());
  JointVector q = home();
  int worst = 0, total = 0, n = 0;
  for (double t = 0; t <= path.duration_s(); t += 1e-3) {
    X.translation() = path.at(t)[0];
    const IkResult r = solve_ik(m, ws, X, q);
    ASSERT_TRUE(r.converged) << "t = " << t;
    worst = std::max(worst, r.iterations);
    total += r.iterations;
    ++n;
    q = r.q;
  }
  std::cout << "IK along the square from the previous sample: " << static_cast<double>(total) / n
            << " evaluations on average, " << worst << " at most\n";
  // One evaluation at the seed plus damped Newton steps from a seed ≤ 1 mm away (1 m/s):
  // 1e-3 → 1e-7 (λ = 1e-3 still damps the first step) → 1e-11 → 1e-15.
  EXPECT_LE(worst, 5);
}

}  // namespace
}  // namespace ilcan::model
