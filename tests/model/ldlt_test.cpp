// The plant's 6×6 L D Lᵀ (ldlt.hpp): it solves M q̈ = τ − h four times per RK4 substep, so an
// error here is an error in every simulated motion.
#include "ilcan/model/ldlt.hpp"

#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <cmath>
#include <random>

#include "ilcan/model/rigid_body_dynamics.hpp"
#include "model_test_util.hpp"

namespace ilcan::model {
namespace {

JointVector random_vector(std::mt19937_64& rng, double scale) {
  std::uniform_real_distribution<double> u(-scale, scale);
  JointVector v;
  for (int i = 0; i < kJoints; ++i) v(i) = u(rng);
  return v;
}

//! A Aᵀ + δ·1 with a spread of eigenvalues like an arm's inertia (10⁻³ … 10 kg m²).
JointMatrix random_spd(std::mt19937_64& rng) {
  JointMatrix A;
  for (int j = 0; j < kJoints; ++j) A.col(j) = random_vector(rng, std::pow(10.0, j / 2.0 - 1.5));
  return A * A.transpose() + 1e-4 * JointMatrix::Identity();
}

TEST(Ldlt, SolvesRandomPositiveDefiniteSystemsAsEigensLltDoes) {
  std::mt19937_64 rng(20261215);
  for (int trial = 0; trial < 200; ++trial) {
    const JointMatrix M = random_spd(rng);
    const JointVector b = random_vector(rng, 10.0);
    JointMatrix F = M;
    ldlt_in_place(F);
    JointVector x = b;
    ldlt_solve(F, x);
    const JointVector ref = M.llt().solve(b);
    EXPECT_LE((x - ref).norm(), 1e-9 * ref.norm()) << "trial " << trial;
    EXPECT_LE((M * x - b).norm(), 1e-12 * (M.norm() * x.norm() + b.norm())) << "trial " << trial;
  }
}

TEST(Ldlt, FactorsAreTheUnitTriangleAndTheInversePivots) {
  std::mt19937_64 rng(7);
  const JointMatrix M = random_spd(rng);
  JointMatrix F = M;
  ldlt_in_place(F);
  JointMatrix L = JointMatrix::Identity();
  JointVector d;
  for (int j = 0; j < kJoints; ++j) {
    d(j) = 1.0 / F(j, j);
    for (int i = j + 1; i < kJoints; ++i) L(i, j) = F(i, j);
  }
  EXPECT_TRUE((d.array() > 0).all());
  EXPECT_LE((L * d.asDiagonal() * L.transpose() - M).norm(), 1e-13 * M.norm());
}

TEST(Ldlt, FactoredMassMatrixAndBiasSolvesTheArmsForwardDynamics) {
  for (const bool synthetic : {false, true}) {
    const RobotModel model =
        synthetic ? RobotModel::from_urdf_string(testing::urdf_of(testing::synthetic_arm()),
                                                 "synth", {}, {"base", "tool"})
                  : testing::m16ib20();
    const RigidBodyDynamics rbd(model, 5.0);
    std::mt19937_64 rng(synthetic ? 2 : 1);
    for (int trial = 0; trial < 50; ++trial) {
      const JointVector q = random_vector(rng, 3.0);
      const JointVector qd = random_vector(rng, 2.0);
      const JointVector qdd = random_vector(rng, 10.0);
      JointVector tau;  // the torque that gives qdd
      rbd.inverse_dynamics(q, qd, qdd, tau);
      JointMatrix F;
      JointVector h;
      rbd.factored_mass_matrix_and_bias(q.array().cos().matrix(), q.array().sin().matrix(), qd,
                                        true, F, h);
      JointVector x = tau - h;
      ldlt_solve(F, x);
      EXPECT_LE((x - qdd).norm(), 1e-9 * qdd.norm())
          << (synthetic ? "synthetic arm" : "shipped robot") << ", trial " << trial;
    }
  }
}

}  // namespace
}  // namespace ilcan::model
