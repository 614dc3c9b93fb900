// The fast path (RigidBodyDynamics: fixed-size RNEA + CRBA) against the KDL reference
// (dynamics.hpp, kinematics.hpp), on the shipped robot and on the synthetic arm (skewed axes,
// rotated inertials, fixed joints with mass in the middle and at the tip), over seeded random
// states; the payload against KDL's M, h plus the point mass's terms through J̄ and J̄̇q̇; and
// no allocation over many calls.
//
// Allocation counting: this binary already interposes the malloc family (no_allocation_test.cpp,
// counters private to that file), so this file counts through a replaced global operator new
// instead (the only one in the binary). The fast path uses fixed-size Eigen only, which never
// reaches the heap; what could allocate there is a std:: container or a `new`, which this sees.
#include "ilcan/model/rigid_body_dynamics.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstddef>
#include <cstdlib>
#include <iostream>
#include <limits>
#include <memory>
#include <new>
#include <stdexcept>
#include <vector>

#include "ilcan/model/dynamics.hpp"
#include "ilcan/model/kinematics.hpp"
#include "model_test_util.hpp"

namespace {
std::size_t g_news = 0;  // single-threaded use only
bool g_news_armed = false;
}  // namespace

// The replacements pair operator new with free(); GCC's -Wmismatched-new-delete cannot tell a
// replacement from a mismatch once it inlines them into a new-expression.
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
// NOLINTBEGIN(misc-new-delete-overloads)
void* operator new(std::size_t n) {
  if (g_news_armed) ++g_news;
  if (void* p = std::malloc(n == 0 ? 1 : n)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t n) {
  if (g_news_armed) ++g_news;
  if (void* p = std::malloc(n == 0 ? 1 : n)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
// NOLINTEND(misc-new-delete-overloads)

namespace ilcan::model {
namespace {

//! Max-norm error of a against b relative to b's max norm (floored so zero stays meaningful).
template <class A, class B>
double rel_err(const A& a, const B& b, double floor) {
  return (a - b).cwiseAbs().maxCoeff() / std::max(b.cwiseAbs().maxCoeff(), floor);
}

constexpr double kTol = 1e-10;

//! Shipped robot (false) or synthetic arm (true).
class FastDynamics : public ::testing::TestWithParam<bool> {
 protected:
  void SetUp() override {
    if (GetParam()) {
      model = std::make_unique<RobotModel>(RobotModel::from_urdf_string(
          testing::urdf_of(testing::synthetic_arm()), "synth", {}, {"base", "tool"}));
    } else {
      model = std::make_unique<RobotModel>(testing::m16ib20());
    }
    ws = std::make_unique<ModelWorkspace>(*model);
  }
  std::unique_ptr<RobotModel> model;
  std::unique_ptr<ModelWorkspace> ws;
};

TEST_P(FastDynamics, EqualsKdlWithoutPayload) {
  const RobotModel& m = *model;
  const RigidBodyDynamics rbd(m);
  auto g = testing::rng(GetParam() ? 811 : 810);
  double worst_M = 0, worst_h = 0, worst_h0 = 0, worst_G = 0, worst_id = 0, worst_both = 0;
  for (std::uint64_t c = 0; c < testing::cases(); ++c) {
    const JointVector q = testing::random_q(m, g);
    const JointVector qd = testing::random_vec(g, 2.0);
    const JointVector qdd = testing::random_vec(g, 10.0);
    const JointMatrix M_ref = mass_matrix(m, *ws, q);
    const JointVector C_ref = coriolis_torque(m, *ws, q, qd);
    const JointVector G_ref = gravity_torque(m, *ws, q);
    const JointVector id_ref = inverse_dynamics(m, *ws, q, qd, qdd);

    JointMatrix M;
    JointVector h, h0, G, tau, h2;
    JointMatrix M2;
    rbd.mass_matrix(q, M);
    rbd.bias_torque(q, qd, true, h);
    rbd.bias_torque(q, qd, false, h0);
    rbd.gravity_torque(q, G);
    rbd.inverse_dynamics(q, qd, qdd, tau);
    rbd.mass_matrix_and_bias(q, qd, true, M2, h2);
    JointMatrix M3;
    JointVector h3;
    rbd.mass_matrix_and_bias(q.array().cos().matrix(), q.array().sin().matrix(), qd, true, M3, h3);
    ASSERT_TRUE(M3 == M2 && h3 == h2) << "case " << c << ": the cos/sin call differs";

    const JointVector h_ref = C_ref + G_ref;
    // Scales: a torque error is judged against the largest torque of the case.
    const double torque_scale = std::max({h_ref.cwiseAbs().maxCoeff(),
                                          C_ref.cwiseAbs().maxCoeff(),
                                          G_ref.cwiseAbs().maxCoeff(), 1e-6});
    worst_M = std::max(worst_M, rel_err(M, M_ref, 1e-6));
    worst_h = std::max(worst_h, rel_err(h, h_ref, torque_scale));
    worst_h0 = std::max(worst_h0, rel_err(h0, C_ref, std::max(C_ref.cwiseAbs().maxCoeff(), 1e-6)));
    worst_G = std::max(worst_G, rel_err(G, G_ref, std::max(G_ref.cwiseAbs().maxCoeff(), 1e-6)));
    worst_id = std::max(
        worst_id, rel_err(tau, id_ref, std::max(id_ref.cwiseAbs().maxCoeff(), torque_scale)));
    worst_both = std::max({worst_both, rel_err(M2, M, 1e-6), rel_err(h2, h, torque_scale)});
    ASSERT_LT(worst_M, kTol) << "case " << c << "\nM\n" << M << "\nKDL\n" << M_ref;
    ASSERT_LT(worst_h, kTol) << "case " << c << "\nh " << h.transpose() << "\nKDL "
                             << h_ref.transpose();
    ASSERT_LT(worst_h0, kTol) << "case " << c << "\nC qd " << h0.transpose() << "\nKDL "
                              << C_ref.transpose();
    ASSERT_LT(worst_G, kTol) << "case " << c << "\nG " << G.transpose() << "\nKDL "
                             << G_ref.transpose();
    ASSERT_LT(worst_id, kTol) << "case " << c << "\ntau " << tau.transpose() << "\nKDL "
                              << id_ref.transpose();
    ASSERT_LT(worst_both, 1e-14) << "case " << c << ": the combined call differs";
  }
  std::cout << "[ fast rbd ] " << (GetParam() ? "synthetic" : "shipped") << ", "
            << testing::cases() << " states: worst relative error M " << worst_M << ", h "
            << worst_h << ", C qd " << worst_h0 << ", G " << worst_G << ", inverse dynamics "
            << worst_id << "\n";
}

TEST_P(FastDynamics, SensorsEqualKdlKinematics) {
  // The simulator's IMU and tracker: X_WE, the specific force and the angular rate of S.
  const RobotModel& m = *model;
  const RigidBodyDynamics rbd(m, 3.0);  // the payload must not matter here
  auto g = testing::rng(GetParam() ? 831 : 830);
  double worst_p = 0, worst_R = 0, worst_f = 0, worst_w = 0;
  for (std::uint64_t c = 0; c < testing::cases(); ++c) {
    const JointVector q = testing::random_q(m, g);
    const JointVector qd = testing::random_vec(g, 2.0);
    const JointVector qdd = testing::random_vec(g, 10.0);
    const Isometry3d X_ref = pose_WE(m, *ws, q);
    const Vector3d f_ref = specific_force_S(m, *ws, q, qd, qdd);
    const Vector3d w_ref = angular_velocity_S(m, *ws, q, qd);
    const Isometry3d X = rbd.pose_WE(q);
    worst_p = std::max(worst_p, (X.translation() - X_ref.translation()).cwiseAbs().maxCoeff());
    worst_R = std::max(worst_R, (X.linear() - X_ref.linear()).cwiseAbs().maxCoeff());
    worst_f = std::max(worst_f, rel_err(rbd.specific_force_S(q, qd, qdd), f_ref, kStandardGravity));
    worst_w = std::max(worst_w, rel_err(rbd.angular_velocity_S(q, qd), w_ref, 1e-6));
    ASSERT_LT(worst_p, 1e-12) << "case " << c << " [m]";
    ASSERT_LT(worst_R, 1e-12) << "case " << c;
    ASSERT_LT(worst_f, kTol) << "case " << c << "\nf "
                             << rbd.specific_force_S(q, qd, qdd).transpose() << "\nKDL "
                             << f_ref.transpose();
    ASSERT_LT(worst_w, kTol) << "case " << c;
  }
  std::cout << "[ fast rbd ] " << (GetParam() ? "synthetic" : "shipped") << " sensors: worst error "
            << "p_WE " << worst_p << " m, R_WE " << worst_R << ", specific force (relative) "
            << worst_f << ", angular rate (relative) " << worst_w << "\n";
}

TEST_P(FastDynamics, PayloadEqualsKdlPlusPointMass) {
  const RobotModel& m = *model;
  auto g = testing::rng(GetParam() ? 821 : 820);
  const Vector3d g_W = gravity_W();
  double worst_M = 0, worst_h = 0, worst_h0 = 0, smallest_effect = 1e300;
  for (std::uint64_t c = 0; c < testing::cases(); ++c) {
    const double mp = std::uniform_real_distribution<double>(0.5, 25.0)(g);
    // Half the cases through the constructor, half through the setter.
    RigidBodyDynamics rbd(m, c % 2 == 0 ? mp : 0.0);
    if (c % 2 != 0) rbd.set_payload(mp);
    ASSERT_EQ(rbd.payload_kg(), mp);
    const JointVector q = testing::random_q(m, g);
    const JointVector qd = testing::random_vec(g, 2.0);
    const Jacobian J = jacobian_WE(m, *ws, q);
    const TranslationalJacobian Jv = J.topRows<3>();
    const Vector3d Jdqd = jacobian_dot_qdot_WE(m, *ws, q, qd).head<3>();
    const JointMatrix M_ref = mass_matrix(m, *ws, q) + mp * Jv.transpose() * Jv;
    const JointVector C_ref = coriolis_torque(m, *ws, q, qd) + mp * Jv.transpose() * Jdqd;
    const JointVector h_ref = C_ref + gravity_torque(m, *ws, q) - mp * Jv.transpose() * g_W;
    JointMatrix M;
    JointVector h, h0;
    rbd.mass_matrix_and_bias(q, qd, true, M, h);
    rbd.bias_torque(q, qd, false, h0);
    worst_M = std::max(worst_M, rel_err(M, M_ref, 1e-6));
    worst_h = std::max(worst_h, rel_err(h, h_ref, 1e-6));
    worst_h0 = std::max(worst_h0, rel_err(h0, C_ref, std::max(h_ref.cwiseAbs().maxCoeff(), 1e-6)));
    // The payload's share is far above the tolerance, so this test can see a wrong payload.
    smallest_effect = std::min(smallest_effect, rel_err(mass_matrix(m, *ws, q), M_ref, 1e-6));
    ASSERT_LT(worst_M, kTol) << "case " << c << " payload " << mp << "\nM\n"
                             << M << "\nreference\n" << M_ref;
    ASSERT_LT(worst_h, kTol) << "case " << c << " payload " << mp << "\nh " << h.transpose()
                             << "\nreference " << h_ref.transpose();
    ASSERT_LT(worst_h0, kTol) << "case " << c << " payload " << mp;
  }
  EXPECT_GT(smallest_effect, 1e3 * kTol);
  std::cout << "[ fast rbd ] " << (GetParam() ? "synthetic" : "shipped") << " with payload, "
            << testing::cases() << " states: worst relative error M " << worst_M << ", h "
            << worst_h << ", C qd " << worst_h0 << "; smallest payload share of M "
            << smallest_effect << "\n";
}

INSTANTIATE_TEST_SUITE_P(Robots, FastDynamics, ::testing::Values(false, true),
                         [](const auto& param_info) { return param_info.param ? "synthetic" : "shipped"; });

TEST(FastDynamicsPayload, SettingItBackToZeroRestoresTheArm) {
  const RobotModel& m = testing::m16ib20();
  ModelWorkspace ws(m);
  RigidBodyDynamics rbd(m, 10.0);
  rbd.set_payload(0.0);
  auto g = testing::rng(830);
  const JointVector q = testing::random_q(m, g);
  JointMatrix M;
  rbd.mass_matrix(q, M);
  EXPECT_LT(rel_err(M, mass_matrix(m, ws, q), 1e-6), kTol);
}

TEST(FastDynamicsPayload, RefusesANegativeOrNonFinitePayload) {
  const RobotModel& m = testing::m16ib20();
  EXPECT_THROW(RigidBodyDynamics(m, -1.0), std::invalid_argument);
  RigidBodyDynamics rbd(m);
  EXPECT_THROW(rbd.set_payload(std::numeric_limits<double>::quiet_NaN()), std::invalid_argument);
  EXPECT_THROW(rbd.set_payload(std::numeric_limits<double>::infinity()), std::invalid_argument);
  EXPECT_EQ(rbd.payload_kg(), 0.0);
}

TEST(FastDynamicsNoAllocation, TheCounterSeesAllocations) {
  std::size_t n = 0;
  {
    g_news_armed = true;
    const std::size_t start = g_news;
    auto v = std::make_unique<std::vector<double>>(16, 1.0);
    n = g_news - start;
    g_news_armed = false;
    EXPECT_EQ((*v)[3], 1.0);
  }
  EXPECT_GE(n, 2U);
}

TEST(FastDynamicsNoAllocation, ManyCallsAllocateNothing) {
  const RobotModel& m = testing::m16ib20();
  const RigidBodyDynamics rbd(m, 7.5);
  auto g = testing::rng(840);
  std::vector<JointVector> q, qd;
  const std::uint64_t n = testing::cases(10000);
  for (std::uint64_t c = 0; c < n; ++c) {
    q.push_back(testing::random_q(m, g));
    qd.push_back(testing::random_vec(g, 2.0));
  }
  JointMatrix M;
  JointVector h, tau;
  double sink = 0;
  g_news_armed = true;
  const std::size_t start = g_news;
  for (std::size_t c = 0; c < q.size(); ++c) {
    rbd.mass_matrix(q[c], M);
    sink += M(0, 0);
    rbd.bias_torque(q[c], qd[c], true, h);
    sink += h(1);
    rbd.gravity_torque(q[c], h);
    sink += h(2);
    rbd.inverse_dynamics(q[c], qd[c], qd[c], tau);
    sink += tau(3);
    rbd.mass_matrix_and_bias(q[c], qd[c], c % 2 == 0, M, h);
    sink += M(5, 5) + h(4);
    sink += rbd.pose_WE(q[c]).translation().x() + rbd.specific_force_S(q[c], qd[c], qd[c]).y() +
            rbd.angular_velocity_S(q[c], qd[c]).z();
  }
  const std::size_t news = g_news - start;
  g_news_armed = false;
  EXPECT_EQ(news, 0U) << "over " << q.size() << " states";
  EXPECT_TRUE(std::isfinite(sink));
}

}  // namespace
}  // namespace ilcan::model
