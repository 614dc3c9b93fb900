// F1/F2 and the iteration-0 tables: τ = F2 F1 q_ld fed open loop into the nominal elastic joint
// (eq. 3 integrated by RK4, torque interpolated linearly between samples) reproduces q_ld on
// the load side; F2 of a learned r_q moves the motor by r_q; eq. (9)–(13) against the rigid-body
// model directly; the limits refused with joint and sample named.
#include "ilcan/ilc/feedforward.hpp"

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <string>

#include "ilc_test_util.hpp"
#include "ilcan/ilc/q_filter.hpp"
#include "ilcan/model/dynamics.hpp"

namespace ilcan::ilc {
namespace {

using model::ElasticJoint;
using model::JointVector;

//! Eq. (3) without disturbance, from rest at (q_m0, q_l0), torque linear between samples.
//! Returns q_l and q_m at the samples.
std::pair<Signal, Signal> simulate_open_loop(const ElasticJoint& j, const Signal& tau, double T,
                                             double q_l0) {
  using State = Eigen::Vector4d;  // q_m, q̇_m, q_l, q̇_l
  const double N = j.gear_ratio;
  auto f = [&](const State& x, double u) {
    const double tl = j.stiffness * (x(0) / N - x(2)) + j.joint_damping * (x(1) / N - x(3));
    State d;
    d << x(1), (u - j.motor_damping * x(1) - tl / N) / j.motor_inertia, x(3),
        (tl - j.load_damping * x(3)) / j.load_inertia;
    return d;
  };
  State x(N * q_l0, 0, q_l0, 0);
  const int sub = 20;
  const double h = T / sub;
  Signal ql(tau.size()), qm(tau.size());
  for (Eigen::Index c = 0; c < tau.size(); ++c) {
    ql(c) = x(2);
    qm(c) = x(0);
    if (c + 1 == tau.size()) break;
    for (int s = 0; s < sub; ++s) {
      auto u = [&](double frac) { return tau(c) + (tau(c + 1) - tau(c)) * frac; };
      const double a0 = static_cast<double>(s) / sub, a1 = (s + 0.5) / sub, a2 = (s + 1.0) / sub;
      const State k1 = f(x, u(a0));
      const State k2 = f(x + 0.5 * h * k1, u(a1));
      const State k3 = f(x + 0.5 * h * k2, u(a1));
      const State k4 = f(x + h * k3, u(a2));
      x += h / 6 * (k1 + 2 * k2 + 2 * k3 + k4);
    }
  }
  return {ql, qm};
}

TEST(Feedforward, F2F1DrivesTheNominalJointAlongTheDesiredLoadTrajectory) {
  const NominalJoints joints = model::elastic_joints(testing::default_config());
  JointVector amp;
  amp << 0.3, 0.2, 0.25, 0.6, 0.6, 0.8;
  const model::JointTrajectory t = testing::out_and_back(testing::home(), amp, 0.5);
  const MotorFeedforward ff = motor_feedforward(joints, t);
  for (int i = 0; i < model::kJoints; ++i) {
    const ElasticJoint& j = joints[static_cast<std::size_t>(i)];
    const auto [ql, qm] =
        simulate_open_loop(j, ff.tau_md.row(i).transpose(), t.period_s, t.q()(i, 0));
    const Signal e = ql - t.q().row(i).transpose();
    const Signal deflection = ff.q_md.row(i).transpose() / j.gear_ratio - t.q().row(i).transpose();
    // Open loop with a free integrator: any torque error would pile up into drift. Residual:
    // Tustin's 1/k and the linear torque interpolation (~1e-3 of the deflection).
    EXPECT_LT(e.cwiseAbs().maxCoeff(), 2e-3 * deflection.cwiseAbs().maxCoeff())
        << "joint " << i + 1 << " max deflection " << deflection.cwiseAbs().maxCoeff();
    EXPECT_LT(e.cwiseAbs().maxCoeff(), 1e-5 * amp(i)) << "joint " << i + 1;
    EXPECT_LT((qm - ff.q_md.row(i).transpose()).cwiseAbs().maxCoeff(), 1e-5 * amp(i) * j.gear_ratio);
  }
}

TEST(Feedforward, F2OfALearnedReferenceMovesTheMotorByIt) {
  // Nominal joint at rest, r_q a smooth (Q-filtered) bump: F2 r_q open loop gives q_m = r_q.
  const NominalJoints joints = model::elastic_joints(testing::default_config());
  const model::JointTrajectory t =
      testing::out_and_back(JointVector::Zero(), JointVector::Constant(1.0), 0.4);
  for (int i = 0; i < model::kJoints; ++i) {
    const ElasticJoint& j = joints[static_cast<std::size_t>(i)];
    const ZeroPhaseLowPass q(j.anti_resonance_hz(), t.period_s);
    const Signal r = q.apply(0.05 * j.gear_ratio * t.q().row(i).transpose());
    JointSeries rs = JointSeries::Zero(model::kJoints, r.size());
    rs.row(i) = r.transpose();
    const JointSeries tau = reference_torque(joints, rs, t.period_s);
    const auto [ql, qm] = simulate_open_loop(j, tau.row(i).transpose(), t.period_s, 0.0);
    EXPECT_LT((qm - r).cwiseAbs().maxCoeff(), 5e-3 * r.cwiseAbs().maxCoeff()) << i + 1;
  }
}

TEST(InitialTables, FollowEquations9To13) {
  const config::RobotConfig& cfg = testing::default_config();
  JointVector amp;
  amp << 0.2, 0.15, 0.15, 0.4, 0.4, 0.5;
  const model::JointTrajectory t = testing::out_and_back(testing::home(), amp, 0.5);
  const control::Tables tab = initial_tables(cfg, testing::m16ib20(), t);
  EXPECT_EQ(tab.header.robot, cfg.robot);
  EXPECT_EQ(tab.header.trajectory, t.name);
  EXPECT_EQ(tab.header.iteration, 0u);
  EXPECT_EQ(tab.header.samples, t.samples());
  EXPECT_EQ(tab.header.joints, 6u);
  EXPECT_DOUBLE_EQ(tab.header.sample_period_s, t.period_s);
  const NominalJoints joints = model::elastic_joints(cfg);
  const MotorFeedforward ff = motor_feedforward(joints, t);
  model::ModelWorkspace ws(testing::m16ib20());
  for (std::size_t c : {std::size_t{0}, std::size_t{350}, std::size_t{600}, t.samples() - 1}) {
    const auto col = static_cast<Eigen::Index>(c);
    const JointVector tau_rigid = model::inverse_dynamics(testing::m16ib20(), ws, t.q().col(col),
                                                          t.qd().col(col), t.qdd().col(col));
    for (std::size_t i = 0; i < 6; ++i) {
      const ElasticJoint& j = joints[i];
      const auto r = static_cast<Eigen::Index>(i);
      const double v = t.qd()(r, col);
      const double tau_ld = tau_rigid(r) + j.load_damping * v +
                            j.load_coulomb * std::tanh(v / 0.01);  // smoothed sgn, 0.01 rad/s
      const double rq = j.gear_ratio / j.stiffness *
                        (tau_ld - j.load_inertia * t.qdd()(r, col) - j.load_damping * v);
      const double vm = ff.qd_md(r, col);
      const double tff = j.motor_inertia * ff.qdd_md(r, col) + j.motor_damping * vm +
                         j.motor_coulomb * std::tanh(vm / (j.gear_ratio * 0.01)) +
                         tau_ld / j.gear_ratio;
      EXPECT_NEAR(tab.r_q_rad[tab.at(c, i)], rq, 1e-9 * (1 + std::abs(rq))) << c << " " << i;
      EXPECT_NEAR(tab.reference_rad[tab.at(c, i)], ff.q_md(r, col) + rq, 1e-9) << c << " " << i;
      EXPECT_NEAR(tab.feedforward_Nm[tab.at(c, i)], tff, 1e-9 * (1 + std::abs(tff)))
          << "eq. (13) at sample " << c << " joint " << i + 1;
    }
  }
  // At rest at the home posture the feedforward is the gravity torque through the gear.
  const JointVector g = model::gravity_torque(testing::m16ib20(), ws, testing::home());
  for (std::size_t i = 0; i < 6; ++i) {
    EXPECT_NEAR(tab.feedforward_Nm[tab.at(0, i)], g(static_cast<Eigen::Index>(i)) / joints[i].gear_ratio,
                1e-9);
  }
}

TEST(InitialTables, RefuseReferenceOutsideTheLimitsNamingJointAndSample) {
  const config::RobotConfig& cfg = testing::default_config();
  JointVector amp = JointVector::Zero();
  amp(2) = cfg.joints[2].limits.position_max_rad + 0.2;  // j3 from 0 past its upper limit
  const model::JointTrajectory t = testing::out_and_back(testing::home(), amp, 2.0);
  try {
    (void)initial_tables(cfg, testing::m16ib20(), t);
    FAIL() << "expected LimitError";
  } catch (const LimitError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("joint j3"), std::string::npos) << m;
    EXPECT_NE(m.find("sample "), std::string::npos) << m;
    EXPECT_NE(m.find("position limits"), std::string::npos) << m;
  }
}

TEST(InitialTables, RefuseTorqueAboveTheLimitNamingJointAndSample) {
  const config::RobotConfig& cfg = testing::default_config();
  JointVector amp = JointVector::Zero();
  amp(3) = 2.0;  // j4: 2 rad in 0.1 s
  const model::JointTrajectory t = testing::out_and_back(testing::home(), amp, 0.1);
  try {
    (void)initial_tables(cfg, testing::m16ib20(), t);
    FAIL() << "expected LimitError";
  } catch (const LimitError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("joint j4"), std::string::npos) << m;
    EXPECT_NE(m.find("sample "), std::string::npos) << m;
    EXPECT_NE(m.find("torque limit"), std::string::npos) << m;
  }
}

TEST(MakeTables, RejectsAPeriodOtherThanTheControlPeriod) {
  const config::RobotConfig& cfg = testing::default_config();
  const model::JointTrajectory t =
      testing::out_and_back(testing::home(), JointVector::Constant(0.1), 0.5, 2e-3);
  const JointSeries z = JointSeries::Zero(6, t.q().cols());
  EXPECT_THROW((void)make_tables(cfg, model::elastic_joints(cfg), t, z, z, 0),
               std::invalid_argument);
}

}  // namespace
}  // namespace ilcan::ilc
