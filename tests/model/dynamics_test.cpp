// M(q), C(q,q̇)q̇ and G(q) against energy: kinetic energy summed over the links from their
// own frames, the gradient of the potential energy, Lagrange's equation, and each other.
#include "ilcan/model/dynamics.hpp"

#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <functional>
#include <numbers>
#include <vector>

#include "ilcan/model/elastic_joint.hpp"
#include "ilcan/model/kinematics.hpp"
#include "model_test_util.hpp"

namespace ilcan::model {
namespace {

using testing::m16ib20;

// Body poses, mass properties (com in the body frame, inertia about it in body axes).
struct Bodies {
  std::function<std::vector<Isometry3d>(const JointVector&)> poses;
  std::vector<double> mass;
  std::vector<Vector3d> com;
  std::vector<Matrix3d> inertia;
};

// The shipped robot: body frames from FK of each link (KDL), inertials as read from the URDF.
Bodies shipped(const RobotModel& m, ModelWorkspace& ws) {
  Bodies b;
  b.poses = [&m, &ws](const JointVector& q) {
    std::vector<Isometry3d> X;
    for (std::size_t i = 0; i < m.bodies().size(); ++i) X.push_back(pose_WL(m, ws, q, i));
    return X;
  };
  for (const auto& body : m.bodies()) {
    b.mass.push_back(body.mass);
    b.com.push_back(body.p_LC);
    b.inertia.push_back(body.I_C_L);
  }
  return b;
}

// The synthetic arm: everything from the test's own tables and Eigen kinematics.
Bodies synthetic(const std::vector<testing::SynthBody>& arm) {
  Bodies b;
  b.poses = [arm](const JointVector& q) { return testing::synthetic_poses(arm, q); };
  for (const auto& body : arm) {
    b.mass.push_back(body.mass);
    b.com.push_back(body.com);
    b.inertia.push_back(body.mass > 0 ? testing::inertia_in_body_frame(body) : Matrix3d::Zero());
  }
  return b;
}

// Σ ½ m v_C² + ½ ωᵀ I_W ω, velocities by central differences of the body poses along q̇.
double kinetic_energy(const Bodies& b, const JointVector& q, const JointVector& qd) {
  const double h = 1e-6;
  const auto Xp = b.poses(q + qd * h);
  const auto Xm = b.poses(q - qd * h);
  const auto X0 = b.poses(q);
  double T = 0;
  for (std::size_t i = 0; i < X0.size(); ++i) {
    const Vector3d v = (Xp[i] * b.com[i] - Xm[i] * b.com[i]) / (2 * h);
    const Vector3d w = testing::omega_fd(Xp[i].linear(), Xm[i].linear(), h);
    const Matrix3d I_W = X0[i].linear() * b.inertia[i] * X0[i].linear().transpose();
    T += 0.5 * b.mass[i] * v.squaredNorm() + 0.5 * w.dot(I_W * w);
  }
  return T;
}

// V = Σ m g z_C.
double potential_energy(const Bodies& b, const JointVector& q) {
  const auto X = b.poses(q);
  double V = 0;
  for (std::size_t i = 0; i < X.size(); ++i)
    V += b.mass[i] * kStandardGravity * (X[i] * b.com[i]).z();
  return V;
}

class Dynamics : public ::testing::TestWithParam<bool> {  // false: shipped, true: synthetic
 protected:
  void SetUp() override {
    if (GetParam()) {
      arm = testing::synthetic_arm();
      model = std::make_unique<RobotModel>(
          RobotModel::from_urdf_string(testing::urdf_of(arm), "synth", {}, {"base", "tool"}));
    } else {
      model = std::make_unique<RobotModel>(m16ib20());
    }
    ws = std::make_unique<ModelWorkspace>(*model);
    bodies = GetParam() ? synthetic(arm) : shipped(*model, *ws);
  }
  std::vector<testing::SynthBody> arm;
  std::unique_ptr<RobotModel> model;
  std::unique_ptr<ModelWorkspace> ws;
  Bodies bodies;
};

TEST_P(Dynamics, MassMatrixIsSymmetricPositiveDefinite) {
  auto g = testing::rng(40);
  for (std::uint64_t c = 0; c < testing::cases(); ++c) {
    const JointVector q = testing::random_q(*model, g);
    const JointMatrix M = mass_matrix(*model, *ws, q);
    ASSERT_LT((M - M.transpose()).cwiseAbs().maxCoeff(), 1e-12 * M.cwiseAbs().maxCoeff());
    const Eigen::SelfAdjointEigenSolver<JointMatrix> eig(M);
    ASSERT_GT(eig.eigenvalues().minCoeff(), 0.0) << "q " << q.transpose();
    ASSERT_EQ(M.llt().info(), Eigen::Success);
  }
}

TEST_P(Dynamics, MassMatrixGivesTheKineticEnergyOfTheLinks) {
  auto g = testing::rng(41);
  for (std::uint64_t c = 0; c < testing::cases(); ++c) {
    const JointVector q = testing::random_q(*model, g);
    const JointVector qd = testing::random_vec(g, 2.0);
    const double T_M = 0.5 * qd.dot(mass_matrix(*model, *ws, q) * qd);
    const double T_links = kinetic_energy(bodies, q, qd);
    ASSERT_NEAR(T_M, T_links, 1e-7 * std::max(1.0, T_links)) << "q " << q.transpose();
  }
}

TEST_P(Dynamics, GravityIsTheGradientOfThePotentialEnergy) {
  auto g = testing::rng(42);
  for (std::uint64_t c = 0; c < testing::cases(); ++c) {
    const JointVector q = testing::random_q(*model, g);
    const JointVector G = gravity_torque(*model, *ws, q);
    JointVector G_fd;
    const double h = 1e-6;
    for (int i = 0; i < kJoints; ++i) {
      JointVector dq = JointVector::Zero();
      dq(i) = h;
      G_fd(i) = (potential_energy(bodies, q + dq) - potential_energy(bodies, q - dq)) / (2 * h);
    }
    ASSERT_LT((G - G_fd).cwiseAbs().maxCoeff(), 1e-6 * std::max(1.0, G_fd.norm()))
        << "q " << q.transpose() << "\nG " << G.transpose() << "\nfd " << G_fd.transpose();
  }
}

// Lagrange: d/dt(M q̇) − ∂T/∂q = M q̈ + [Ṁ q̇ − ½ ∇_q(q̇ᵀ M q̇)], so C q̇ is the bracket.
TEST_P(Dynamics, CoriolisFollowsFromTheMassMatrixByLagrange) {
  auto g = testing::rng(43);
  for (std::uint64_t c = 0; c < testing::cases(); ++c) {
    const JointVector q = testing::random_q(*model, g);
    const JointVector qd = testing::random_vec(g, 2.0);
    const double h = 1e-6;
    const JointMatrix Mdot =
        (mass_matrix(*model, *ws, q + qd * h) - mass_matrix(*model, *ws, q - qd * h)) / (2 * h);
    JointVector grad;
    for (int i = 0; i < kJoints; ++i) {
      JointVector dq = JointVector::Zero();
      dq(i) = h;
      grad(i) = (qd.dot(mass_matrix(*model, *ws, q + dq) * qd) -
                 qd.dot(mass_matrix(*model, *ws, q - dq) * qd)) /
                (2 * h);
    }
    const JointVector Cqd = coriolis_torque(*model, *ws, q, qd);
    const JointVector expected = Mdot * qd - 0.5 * grad;
    ASSERT_LT((Cqd - expected).cwiseAbs().maxCoeff(), 1e-6 * std::max(1.0, expected.norm()))
        << "q " << q.transpose() << "\nCqd " << Cqd.transpose() << "\nLagrange "
        << expected.transpose();
    // Passivity: q̇ᵀ C q̇ = ½ q̇ᵀ Ṁ q̇.
    ASSERT_NEAR(qd.dot(Cqd), 0.5 * qd.dot(Mdot * qd), 1e-6 * std::max(1.0, expected.norm()));
  }
}

TEST_P(Dynamics, ForwardDynamicsInvertsInverseDynamics) {
  auto g = testing::rng(44);
  for (std::uint64_t c = 0; c < testing::cases(); ++c) {
    const JointVector q = testing::random_q(*model, g);
    const JointVector qd = testing::random_vec(g, 2.0);
    const JointVector qdd = testing::random_vec(g, 10.0);
    const JointVector tau = inverse_dynamics(*model, *ws, q, qd, qdd);
    ASSERT_LT((forward_dynamics(*model, *ws, q, qd, tau) - qdd).norm(), 1e-8 * (1 + qdd.norm()));
    // C q̇ is quadratic in q̇ and G does not depend on it.
    ASSERT_LT(
        (coriolis_torque(*model, *ws, q, 2 * qd) - 4 * coriolis_torque(*model, *ws, q, qd)).norm(),
        1e-9 * (1 + coriolis_torque(*model, *ws, q, qd).norm()));
  }
}

INSTANTIATE_TEST_SUITE_P(ShippedAndSynthetic, Dynamics, ::testing::Values(false, true),
                         [](const auto& p) { return p.param ? "Synthetic" : "M16ib20"; });

TEST(Dynamics, GravityHoldsTheArmAtHome) {
  const RobotModel& m = m16ib20();
  ModelWorkspace ws(m);
  const JointVector G = gravity_torque(m, ws, JointVector::Zero());
  EXPECT_NEAR(G(0), 0.0, 1e-12);  // J1 is vertical
  // Upper arm upright over J2: links 3–6 are ahead of J2 and J3 alike, so G2 = −G3 (axes ±y).
  EXPECT_NEAR(G(1), -G(2), 1e-9);
  EXPECT_GT(std::abs(G(1)), 50.0);
}

// default.yaml says its M_n are diag M(q_home) of the URDF at q_home = [0,0,0,0,−90°,0].
TEST(Dynamics, ConfiguredLoadInertiasAreTheHomeDiagonal) {
  const RobotModel& m = m16ib20();
  ModelWorkspace ws(m);
  JointVector home = JointVector::Zero();
  home(4) = -std::numbers::pi / 2;
  const JointVector Mn = nominal_load_inertia(m, ws, home);
  const auto joints = elastic_joints(testing::default_config());
  for (int i = 0; i < kJoints; ++i) {
    const double configured = joints[static_cast<std::size_t>(i)].load_inertia;
    EXPECT_NEAR(configured, Mn(i), 1e-3 * Mn(i)) << "joint " << i + 1;
  }
}

}  // namespace
}  // namespace ilcan::model
