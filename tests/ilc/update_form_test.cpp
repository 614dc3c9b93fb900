// The update form on a perfect model (issue 18): six decoupled linear elastic joints exactly as
// nominal, with the rigid-body torques the model knows (gravity, Coriolis, the coupling of
// M(q), Coulomb friction) as repetitive disturbances along the desired trajectory, so that the
// initial tables (eq. 9–13) are right up to discretization. Learning must then keep the error
// where it is. The literal eq. (29)–(30) low-pass the model-based r_q,0 and τ_nl,0 again in
// every run and the error grows; the increment form x_0 + Q(x_k − x_0) + γ L Q e does not.
#include <gtest/gtest.h>

#include <cmath>
#include <iostream>
#include <random>

#include "ilc_test_util.hpp"
#include "ilcan/control/pid.hpp"
#include "ilcan/ilc/feedforward.hpp"
#include "ilcan/ilc/learn.hpp"

namespace ilcan::ilc {
namespace {

using model::JointVector;

//! The perfect plant of one joint: the nominal joint, its load pushed by d_l and its motor by
//! d_m (the parts of eq. 11–12 that are not in the linear model), along the desired motion.
struct Disturbances {
  JointSeries d_l;  //!< load side [Nm]: −(τ̂_ld − M_n q̈_ld − D_l q̇_ld)
  JointSeries d_m;  //!< motor side [Nm]: −(τ̂_md,0 − M_m q̈_md − D_m q̇_md)
};

Disturbances disturbances(const NominalJoints& nominal, const model::JointTrajectory& traj) {
  const config::RobotConfig& cfg = testing::default_config();
  const InitialUpdates u = initial_updates(cfg, testing::m16ib20(), traj);
  const MotorFeedforward ff = motor_feedforward(nominal, traj);
  const Eigen::Index n = traj.q().cols();
  Disturbances d{JointSeries(6, n), JointSeries(6, n)};
  for (int i = 0; i < 6; ++i) {
    const model::ElasticJoint& j = nominal[static_cast<std::size_t>(i)];
    d.d_l.row(i) = -(u.tau_ld.row(i) - j.load_inertia * traj.qdd().row(i) -
                     j.load_damping * traj.qd().row(i));
    d.d_m.row(i) = -(u.tau_ff.row(i) - u.tau_ld.row(i) / j.gear_ratio -
                     j.motor_inertia * ff.qdd_md.row(i) - j.motor_damping * ff.qd_md.row(i));
  }
  return d;
}

//! One run: the nominal joints in deviation from the equilibrium at sample 0 (at rest,
//! K_J δ = −d_l(0), motor torque −d_m(0) − d_l(0)/N), ZOH-exact; the "estimator" is exact.
Measurements run(const control::Tables& tab, const NominalJoints& nominal,
                 const model::JointTrajectory& traj, const Disturbances& d) {
  const config::RobotConfig& cfg = testing::default_config();
  const Eigen::Index n = traj.q().cols();
  const double T = traj.period_s;
  Measurements m{JointSeries(6, n), JointSeries(6, n), JointSeries(6, n),
                 JointSeries(6, n), JointSeries(6, n), JointSeries(6, n)};
  for (std::size_t i = 0; i < 6; ++i) {
    const model::ElasticJoint& j = nominal[i];
    const model::DecoupledJoint p = model::decoupled_model(j);
    testing::Stepper qm(model::discretize(p.P_mu, T)), qdm(model::discretize(p.P_mu.times_s(1), T));
    testing::Stepper ql(model::discretize(p.P_lu, T)), qdl(model::discretize(p.P_lu.times_s(1), T));
    testing::Stepper qddl(model::discretize(p.P_lu.times_s(2), T));
    testing::Stepper lm(model::discretize(p.P_md, T)), ldm(model::discretize(p.P_md.times_s(1), T));
    testing::Stepper ll(model::discretize(p.P_ld, T)), ldl(model::discretize(p.P_ld.times_s(1), T));
    control::Pid pid = control::Pid::for_joint(cfg.joints[i], T);
    const auto r = static_cast<Eigen::Index>(i);
    const double N = j.gear_ratio;
    const double q0 = traj.q()(r, 0);
    const double dl0 = d.d_l(r, 0), dm0 = d.d_m(r, 0);
    const double delta0 = -dl0 / j.stiffness;
    const double u_eq = -dm0 - dl0 / N;
    Signal vl(n);  // the load-disturbance part of q̇_l
    for (Eigen::Index c = 0; c < n; ++c) {
      const auto at = tab.at(static_cast<std::size_t>(c), i);
      m.q_m(r, c) = N * (q0 + delta0) + qm.output() + lm.output();
      m.qd_m(r, c) = qdm.output() + ldm.output();
      m.q_l(r, c) = q0 + ql.output() + ll.output();
      m.qd_l(r, c) = qdl.output() + ldl.output();
      vl(c) = ldl.output();
      m.qdd_l(r, c) = qddl.output();  // + the load part, after the run
      const double u = pid.step(tab.reference_rad[at], m.q_m(r, c), tab.feedforward_Nm[at]);
      m.tau_cmd_Nm(r, c) = u;
      for (testing::Stepper* s : {&qm, &qdm, &ql, &qdl, &qddl}) s->update(u - u_eq + d.d_m(r, c) - dm0);
      for (testing::Stepper* s : {&lm, &ldm, &ll, &ldl}) s->update(d.d_l(r, c) - dl0);
    }
    // P_ld s² is not strictly proper (a load torque accelerates the load at once): the load
    // part of q̈_l is the central difference of the load part of q̇_l.
    m.qdd_l.row(r) += central_derivative(vl, T).transpose();
  }
  return m;
}

double rms_load(const Measurements& m, const model::JointTrajectory& t, int i) {
  const Signal e = (t.q().row(i) - m.q_l.row(i)).transpose();
  return std::sqrt(e.squaredNorm() / static_cast<double>(e.size()));
}

model::JointTrajectory test_trajectory() {
  JointVector amp;
  amp << 0.2, 0.15, 0.15, 0.4, 0.4, 0.5;
  return testing::out_and_back(testing::home(), amp, 0.5);
}

//! Sum over joints of the RMS load error of run 0 and of each of `iterations` learned runs.
std::vector<double> learn(UpdateForm form, int iterations, Setting setting) {
  const config::RobotConfig& cfg = testing::default_config();
  const NominalJoints nominal = model::elastic_joints(cfg);
  const model::JointTrajectory traj = test_trajectory();
  const Disturbances d = disturbances(nominal, traj);
  LearnOptions options;
  options.update = form;
  options.divergence_guard = false;  // the literal form is to be watched, not refused
  control::Tables tab = initial_tables(cfg, testing::m16ib20(), traj);
  LearnState state = initial_learn_state(setting);
  std::vector<double> total;
  Measurements m = run(tab, nominal, traj, d);
  for (int k = 0;; ++k) {
    double sum = 0;
    for (int i = 0; i < 6; ++i) sum += rms_load(m, traj, i);
    total.push_back(sum);
    if (k == iterations) break;
    const LearnResult res =
        learn_step(cfg, testing::m16ib20(), traj, tab, state, setting, m, options);
    tab = res.tables;
    state = res.state;
    m = run(tab, nominal, traj, d);
  }
  return total;
}

// TrqILC(L) keeps r_q at r_q,0 in the increment form (γ_r ≡ 0), and the literal form filters
// it once more every run: its error grows run after run (measured, Q at the default 0.55×:
// 1.74 → 2.17 mrad summed over the joints in runs 1 → 6, the increment form 1.34 throughout).
TEST(UpdateForm, OnAPerfectModelTheLiteralFormDriftsAndTheIncrementFormDoesNot) {
  const int iterations = 6;
  const std::vector<double> inc = learn(UpdateForm::kIncrement, iterations, Setting::kTrqIlcLoad);
  const std::vector<double> lit = learn(UpdateForm::kLiteral, iterations, Setting::kTrqIlcLoad);
  for (std::size_t k = 0; k < inc.size(); ++k) {
    std::cout << "TrqILC(L) run " << k << ": sum of load rms [mrad] increment " << 1e3 * inc[k]
              << ", literal " << 1e3 * lit[k] << "\n";
  }
  ASSERT_DOUBLE_EQ(inc[0], lit[0]);  // the same initial tables
  EXPECT_NEAR(inc.back(), inc[2], 0.01 * inc[2]) << "the increment form drifted";
  for (int k = 2; k <= iterations; ++k)
    EXPECT_GT(lit[static_cast<std::size_t>(k)], lit[static_cast<std::size_t>(k - 1)])
        << "the literal form's error did not grow in run " << k;
  EXPECT_GT(lit.back(), 1.15 * lit[1]);
  EXPECT_GT(lit.back(), 1.4 * inc.back());
}

// The hybrid RefILC(L)+TrqILC(L): learning on the increment ends below run 0, the literal form
// well above the increment form (measured: 1.20 → 0.50 and 0.88 mrad in 6 runs).
TEST(UpdateForm, OnAPerfectModelTheHybridLearnsFurtherOnTheIncrement) {
  const int iterations = 6;
  const std::vector<double> inc = learn(UpdateForm::kIncrement, iterations, Setting::kHybridLoad);
  const std::vector<double> lit = learn(UpdateForm::kLiteral, iterations, Setting::kHybridLoad);
  for (std::size_t k = 0; k < inc.size(); ++k) {
    std::cout << "hybrid run " << k << ": sum of load rms [mrad] increment " << 1e3 * inc[k]
              << ", literal " << 1e3 * lit[k] << "\n";
  }
  EXPECT_LT(inc.back(), 0.6 * inc[0]);
  EXPECT_GT(lit.back(), 1.4 * inc.back());
}

// Eq. (31a)'s norm: with white noise on the estimated q̈_l (what the inverse differential
// kinematics leaves, issue 18: 38 rad/s² rms against 1.9 true on joint 2), GainNorm::kFiltered
// takes ‖Q e_p‖₂, which the noise hardly reaches, and kLiteral the raw ‖e_p‖₂.
TEST(GainNorm, FilteredNormIgnoresAccelerationNoise) {
  const config::RobotConfig& cfg = testing::default_config();
  const NominalJoints nominal = model::elastic_joints(cfg);
  const model::JointTrajectory traj = test_trajectory();
  const Disturbances d = disturbances(nominal, traj);
  const control::Tables tab = initial_tables(cfg, testing::m16ib20(), traj);
  Measurements m = run(tab, nominal, traj, d);
  std::mt19937_64 g(18);
  std::normal_distribution<double> noise(0.0, 20.0);
  for (Eigen::Index c = 0; c < m.qdd_l.cols(); ++c)
    for (int i = 0; i < 6; ++i) m.qdd_l(i, c) += noise(g);
  LearnOptions lit, filt;
  lit.gain_norm = GainNorm::kLiteral;
  filt.gain_norm = GainNorm::kFiltered;
  const LearnState s0 = initial_learn_state(Setting::kHybridLoad);
  const LearnResult a = learn_step(cfg, testing::m16ib20(), traj, tab, s0, Setting::kHybridLoad, m, lit);
  const LearnResult b = learn_step(cfg, testing::m16ib20(), traj, tab, s0, Setting::kHybridLoad, m, filt);
  for (std::size_t i = 0; i < 6; ++i) {
    const JointReport& ja = a.report.joints[i];
    const JointReport& jb = b.report.joints[i];
    EXPECT_NEAR(ja.ep_norm2, ja.ep_rms * std::sqrt(static_cast<double>(m.qdd_l.cols())),
                1e-9 * ja.ep_norm2) << "joint " << i + 1;
    EXPECT_NEAR(jb.ep_norm2, jb.ep_filtered_rms * std::sqrt(static_cast<double>(m.qdd_l.cols())),
                1e-9 * jb.ep_norm2) << "joint " << i + 1;
    EXPECT_LT(jb.ep_norm2, 0.5 * ja.ep_norm2) << "joint " << i + 1;
    EXPECT_EQ(a.state.joints[i].ep_norm2, ja.ep_norm2);  // what the next step's ratio uses
    EXPECT_EQ(b.state.joints[i].ep_norm2, jb.ep_norm2);
  }
}

// Per-joint trust: an estimator σ equal to a joint's RMS error halves both its gains, a σ of 0
// leaves them; the schedule's state keeps the untrusted gains; without σ trust is refused.
TEST(Trust, ScalesEachJointsGainsByItsEstimateCertainty) {
  const config::RobotConfig& cfg = testing::default_config();
  const NominalJoints nominal = model::elastic_joints(cfg);
  const model::JointTrajectory traj = test_trajectory();
  const control::Tables tab = initial_tables(cfg, testing::m16ib20(), traj);
  Measurements m = run(tab, nominal, traj, disturbances(nominal, traj));
  LearnOptions plain, trusting;
  trusting.trust = true;
  const LearnState s0 = initial_learn_state(Setting::kHybridLoad);
  EXPECT_THROW((void)learn_step(cfg, testing::m16ib20(), traj, tab, s0, Setting::kHybridLoad, m,
                                trusting),
               std::invalid_argument);
  m.q_l_std = JointSeries::Zero(6, traj.q().cols());
  const double e3 = rms_load(m, traj, 2);
  m.q_l_std.row(2).setConstant(e3);  // joint 3: σ = its RMS error
  const LearnResult a = learn_step(cfg, testing::m16ib20(), traj, tab, s0, Setting::kHybridLoad, m, plain);
  const LearnResult b = learn_step(cfg, testing::m16ib20(), traj, tab, s0, Setting::kHybridLoad, m, trusting);
  for (std::size_t i = 0; i < 6; ++i) {
    const double t = i == 2 ? 0.5 : 1.0;
    EXPECT_NEAR(b.report.joints[i].trust, t, 1e-12) << "joint " << i + 1;
    EXPECT_NEAR(b.report.joints[i].gains.gamma_u, t * a.report.joints[i].gains.gamma_u, 1e-12);
    EXPECT_NEAR(b.report.joints[i].gains.gamma_r, t * a.report.joints[i].gains.gamma_r, 1e-12);
    EXPECT_EQ(b.state.joints[i].gamma_u, a.state.joints[i].gamma_u);
  }
  EXPECT_GT((b.r_q.row(2) - a.r_q.row(2)).cwiseAbs().maxCoeff(), 0.0);  // joint 3 learned less
  EXPECT_EQ((b.r_q.row(0) - a.r_q.row(0)).cwiseAbs().maxCoeff(), 0.0);
}

TEST(UpdateForm, NamesParseAndPrint) {
  EXPECT_EQ(parse_update_form("increment"), UpdateForm::kIncrement);
  EXPECT_EQ(parse_update_form("literal"), UpdateForm::kLiteral);
  EXPECT_EQ(to_string(UpdateForm::kLiteral), "literal");
  EXPECT_EQ(parse_gain_norm("filtered"), GainNorm::kFiltered);
  EXPECT_EQ(to_string(GainNorm::kLiteral), "literal");
  try {
    (void)parse_update_form("Literal");
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("'Literal'"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("\"increment\""), std::string::npos) << e.what();
  }
  EXPECT_THROW((void)parse_gain_norm(""), std::invalid_argument);
}

}  // namespace
}  // namespace ilcan::ilc
