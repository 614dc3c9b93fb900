// Rough load-side estimate of eq. (35): a single elastic joint of eq. (3) integrated here
// (RK4, 20 substeps per sample) under PD control and a load disturbance; with the exact model
// the estimate tracks the true load angle to a small fraction of the joint deflection. Plus the
// static case, the hold-exactness of the lag's discretization, and the Euler differences.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <random>
#include <stdexcept>

#include "ilcan/estimation/rough_estimate.hpp"
#include "test_options.hpp"

namespace ilcan::estimation {
namespace {

model::ElasticJoint test_joint() {
  model::ElasticJoint j;
  j.gear_ratio = 100;
  j.motor_inertia = 2e-4;
  j.load_inertia = 5;
  j.stiffness = 2e4;      // anti-resonance √(K/M_n) ≈ 10 Hz
  j.joint_damping = 10;   // τ = D_J/K_J = 0.5 ms
  j.load_damping = 1;
  j.motor_damping = 1e-3;
  j.motor_coulomb = 0.02;
  return j;
}

struct JointRun {
  Eigen::VectorXd q_m, tau_m, qdd_m, q_l;
};

// Eq. (3) with a constant load torque d_l = −d0 (gravity-like), τ_m = PD on a motor reference.
JointRun simulate_joint(const model::ElasticJoint& p, double dt, int samples, double d0,
                        bool smooth_friction = false, double amplitude = 0.4) {
  const double N = p.gear_ratio;
  const auto reference = [&](double t) {
    return N * (amplitude * std::sin(2 * std::numbers::pi * 0.7 * t) +
                amplitude / 20 * std::sin(2 * std::numbers::pi * 6.0 * t));
  };
  const double kp = 2.0;
  const double kd = 0.05;
  using State = Eigen::Vector4d;  // q_m, q̇_m, q_l, q̇_l
  const auto torque = [&](const State& x, double t) { return kp * (reference(t) - x(0)) - kd * x(1); };
  const auto sgn = [&](double v) {
    if (smooth_friction) return p.motor_coulomb_sign(v);  // the simulated plant's shape
    return v > 0 ? 1.0 : (v < 0 ? -1.0 : 0.0);
  };
  const auto f = [&](const State& x, double t, double* qdd_m) {
    const double joint = p.stiffness * (x(0) / N - x(2)) + p.joint_damping * (x(1) / N - x(3));
    const double a_m = (torque(x, t) - p.motor_damping * x(1) - p.motor_coulomb * sgn(x(1)) -
                        joint / N) /
                       p.motor_inertia;
    const double a_l = (joint - p.load_damping * x(3) - d0) / p.load_inertia;
    if (qdd_m != nullptr) *qdd_m = a_m;
    return State(x(1), a_m, x(3), a_l);
  };
  // Start at the static equilibrium under d0: the PD holds d0/N on the motor, the spring d0.
  State x(0, 0, 0, 0);
  x(0) = reference(0) - d0 / (N * kp);
  x(2) = x(0) / N - d0 / p.stiffness;
  JointRun r;
  r.q_m.resize(samples);
  r.tau_m.resize(samples);
  r.qdd_m.resize(samples);
  r.q_l.resize(samples);
  const int sub = 20;
  const double h = dt / sub;
  for (int k = 0; k < samples; ++k) {
    const double t = k * dt;
    double a_m = 0;
    (void)f(x, t, &a_m);
    r.q_m(k) = x(0);
    r.tau_m(k) = torque(x, t);
    r.qdd_m(k) = a_m;
    r.q_l(k) = x(2);
    for (int s = 0; s < sub; ++s) {
      const double ts = t + s * h;
      const State k1 = f(x, ts, nullptr);
      const State k2 = f(x + 0.5 * h * k1, ts + 0.5 * h, nullptr);
      const State k3 = f(x + 0.5 * h * k2, ts + 0.5 * h, nullptr);
      const State k4 = f(x + h * k3, ts + h, nullptr);
      x += h / 6 * (k1 + 2 * k2 + 2 * k3 + k4);
    }
  }
  return r;
}

TEST(RoughEstimate, TracksTheLoadOfAnExactlyModelledElasticJoint) {
  const model::ElasticJoint p = test_joint();
  const double dt = 1e-3;
  const JointRun run = simulate_joint(p, dt, 5000, 40.0);
  const Eigen::VectorXd qd_m = euler_velocity(run.q_m, dt);
  RoughEstimateOptions exact;  // this plant has the exact sgn
  exact.coulomb_sign = CoulombSign::kExact;
  const Eigen::VectorXd q_hat =
      rough_load_position(p, dt, run.q_m, qd_m, run.tau_m, run.qdd_m, exact);
  const Eigen::VectorXd deflection = run.q_m / p.gear_ratio - run.q_l;
  const Eigen::VectorXd error = q_hat - run.q_l;
  const double dev = (deflection.array() - deflection.mean()).abs().maxCoeff();
  // The deflection has a 2 mrad static part (40 Nm / K_J) and a dynamic part.
  EXPECT_GT(deflection.cwiseAbs().maxCoeff(), 1.5e-3);
  EXPECT_GT(dev, 1e-4);
  // Skip the first samples (Euler difference and start of the lag), then 2 % of the deflection.
  const double worst = error.tail(4990).cwiseAbs().maxCoeff();
  EXPECT_LT(worst, 0.02 * deflection.cwiseAbs().maxCoeff()) << "worst " << worst;
  // The motor angle alone (rigid-joint assumption) is off by the deflection: > 25× worse.
  EXPECT_GT(deflection.tail(4990).cwiseAbs().maxCoeff(), 25 * worst);
}

// Issue 19: eq. (35)'s Coulomb term uses the nominal model's smoothed sign, the function the
// feedforward of eq. (12) uses (ElasticJoint::motor_coulomb_sign). On a joint whose friction
// has that shape (the simulated plant's) and that moves slowly — a small motion, its motor
// speed crossing the smoothing band often — the default estimate stays within a small fraction
// of the deflection; the paper's exact sgn jumps by 2 N F_mc/K_J at every noisy sign change.
TEST(RoughEstimate, CoulombSignIsTheFeedforwardsSmoothedOne) {
  model::ElasticJoint p = test_joint();
  p.motor_coulomb = 0.3;  // 2 N F_mc / K_J = 3 mrad
  const double dt = 1e-3;
  const JointRun run = simulate_joint(p, dt, 4000, 40.0, true, 0.0005);
  const Eigen::VectorXd qd_m = euler_velocity(run.q_m, dt);
  RoughEstimateOptions exact;
  exact.coulomb_sign = CoulombSign::kExact;
  const Eigen::VectorXd smooth = rough_load_position(p, dt, run.q_m, qd_m, run.tau_m, run.qdd_m);
  const Eigen::VectorXd sharp =
      rough_load_position(p, dt, run.q_m, qd_m, run.tau_m, run.qdd_m, exact);
  const auto rms = [&](const Eigen::VectorXd& q) {
    const Eigen::VectorXd e = (q - run.q_l).tail(3990);
    return std::sqrt(e.squaredNorm() / static_cast<double>(e.size()));
  };
  // The shared function: the feedforward's sign at the motor side's band N·v_s.
  EXPECT_DOUBLE_EQ(p.motor_coulomb_sign(p.gear_ratio * model::kCoulombSpeed_rad_s), std::tanh(1.0));
  std::printf("low-speed joint: rough rms smoothed sgn %.3g mrad, exact sgn %.3g mrad\n",
              1e3 * rms(smooth), 1e3 * rms(sharp));
  EXPECT_LT(rms(smooth), 0.1e-3);
  EXPECT_GT(rms(sharp), 5 * rms(smooth));
}

TEST(RoughEstimate, WrongGearPlacementWouldNotTrack) {
  // The oracle above must be able to fail: τ_m/N instead of N τ_m misses the deflection.
  const model::ElasticJoint p = test_joint();
  const double dt = 1e-3;
  const JointRun run = simulate_joint(p, dt, 2000, 40.0);
  const Eigen::VectorXd qd_m = euler_velocity(run.q_m, dt);
  const Eigen::VectorXd good = rough_load_position(p, dt, run.q_m, qd_m, run.tau_m, run.qdd_m);
  const double n2 = p.gear_ratio * p.gear_ratio;
  const Eigen::VectorXd wrong = rough_load_position(p, dt, run.q_m, qd_m, run.tau_m / n2,
                                                    run.qdd_m / n2);
  const double e_good = (good - run.q_l).tail(1990).cwiseAbs().maxCoeff();
  const double e_wrong = (wrong - run.q_l).tail(1990).cwiseAbs().maxCoeff();
  EXPECT_GT(e_wrong, 10 * e_good);
}

TEST(RoughEstimate, StaticLoadGivesTheSpringDeflection) {
  model::ElasticJoint p = test_joint();
  p.motor_coulomb = 0.3;  // at rest sgn(0) = 0: no Coulomb term
  const double dt = 1e-3;
  const int n = 50;
  const Eigen::VectorXd q_m = Eigen::VectorXd::Constant(n, 12.0);
  const Eigen::VectorXd tau = Eigen::VectorXd::Constant(n, 0.5);
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(n);
  const Eigen::VectorXd q = rough_load_position(p, dt, q_m, zero, tau, zero);
  const double expected = 12.0 / 100 - 100 * 0.5 / 2e4;  // q_m/N − N τ_m / K_J
  EXPECT_NEAR((q.array() - expected).abs().maxCoeff(), 0.0, 1e-15);
}

TEST(RoughEstimate, LagIsExactForPiecewiseLinearTorque) {
  // (D s + K) z = v with v a ramp: z(t) = (v(t) − D/K v̇)/K + transient e^{−t K/D} (z(0)=v0/K).
  model::ElasticJoint p = test_joint();
  p.joint_damping = 40;  // τ = 2 ms, two samples
  p.motor_inertia = 0;
  p.motor_damping = 0;
  p.motor_coulomb = 0;
  const double dt = 1e-3;
  const int n = 30;
  Eigen::VectorXd tau(n);
  for (int k = 0; k < n; ++k) tau(k) = 0.2 + 0.05 * k;  // v = N τ: slope N·50 Nm/s
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(n);
  const Eigen::VectorXd q = rough_load_position(p, dt, zero, zero, tau, zero);
  const double K = p.stiffness;
  const double tc = p.joint_damping / K;
  const double v0 = 100 * 0.2;
  const double slope = 100 * 0.05 / dt;
  for (int k = 0; k < n; ++k) {
    const double t = k * dt;
    const double z = (v0 + slope * (t - tc)) / K + slope * tc / K * std::exp(-t / tc);
    EXPECT_NEAR(-q(k), z, 1e-14) << "sample " << k;
  }
}

TEST(RoughEstimate, EulerVelocityAndInputChecks) {
  model::JointSeries q(model::kJoints, 4);
  for (int j = 0; j < 4; ++j) q.col(j).setConstant(0.5 * j * j);
  const model::JointSeries v = euler_velocity(q, 0.5);
  EXPECT_DOUBLE_EQ(v(0, 0), 1.0);  // column 0 copies column 1
  EXPECT_DOUBLE_EQ(v(0, 1), 1.0);
  EXPECT_DOUBLE_EQ(v(0, 3), 5.0);

  std::array<model::ElasticJoint, model::kJoints> joints;
  joints.fill(test_joint());
  const model::JointSeries z = model::JointSeries::Zero(model::kJoints, 4);
  EXPECT_NO_THROW((void)rough_load_estimate(joints, 1e-3, z, z, z));
  const model::JointSeries short_series = model::JointSeries::Zero(model::kJoints, 3);
  EXPECT_THROW((void)rough_load_estimate(joints, 1e-3, z, short_series, z), std::invalid_argument);
  EXPECT_THROW((void)rough_load_estimate(joints, 0.0, z, z, z), std::invalid_argument);
  joints[3].stiffness = 0;
  try {
    (void)rough_load_estimate(joints, 1e-3, z, z, z);
    FAIL() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("joint 4"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace ilcan::estimation
