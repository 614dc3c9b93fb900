// The decoupled elastic-joint model of eq. (3)/(5): the transfer functions against the
// Laplace-domain equations solved directly, a time-domain simulation of eq. (3), their DC gains
// and poles against the parameters, the default configuration's anti-resonances and
// resonances, and the discrete models against the continuous ones below 50 Hz.
#include "ilcan/model/elastic_joint.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <complex>
#include <numbers>
#include <random>
#include <stdexcept>
#include <vector>

#include "model_test_util.hpp"

namespace ilcan::model {
namespace {

using Complex = std::complex<double>;
constexpr double kPi = std::numbers::pi;
constexpr double kPeriod = 1e-3;  // default.yaml control_period_us

std::array<ElasticJoint, kJoints> configured() { return elastic_joints(testing::default_config()); }

ElasticJoint undamped(ElasticJoint j) {
  j.joint_damping = j.load_damping = j.motor_damping = 0;
  return j;
}

TEST(ElasticJoint, TransferFunctionsSolveTheLaplaceDomainEquations) {
  auto g = testing::rng(60);
  std::uniform_real_distribution<double> u(-1, 1);
  for (const ElasticJoint& j : configured()) {
    const DecoupledJoint m = decoupled_model(j);
    const double N = j.gear_ratio;
    for (int c = 0; c < 50; ++c) {
      const Complex s(300 * u(g), 600 * u(g));
      // Eq. (3) transformed: [a, −k/N; −k/N, b] [Q_m; Q_l] = [U; D_l].
      const Complex k = j.joint_damping * s + j.stiffness;
      const Complex a = j.motor_inertia * s * s + j.motor_damping * s + k / (N * N);
      const Complex b = j.load_inertia * s * s + j.load_damping * s + k;
      Eigen::Matrix2cd A;
      A << a, -k / N, -k / N, b;
      const Eigen::Matrix2cd inv = A.inverse();  // columns: response to U, to D_l
      const double tol = 1e-9;
      EXPECT_LT(std::abs(m.P_mu(s) - inv(0, 0)), tol * std::abs(inv(0, 0)));
      EXPECT_LT(std::abs(m.P_lu(s) - inv(1, 0)), tol * std::abs(inv(1, 0)));
      EXPECT_LT(std::abs(m.P_md(s) - inv(0, 1)), tol * std::abs(inv(0, 1)));
      EXPECT_LT(std::abs(m.P_ld(s) - inv(1, 1)), tol * std::abs(inv(1, 1)));
    }
  }
}

// Eq. (3) without Coulomb friction, integrated by RK4 with the torque held over each period,
// sampled at the period: the ZOH models must reproduce q_m and q_l sample by sample.
TEST(ElasticJoint, ZohModelsReproduceASimulationOfEquation3) {
  auto g = testing::rng(61);
  std::uniform_real_distribution<double> u(-1, 1);
  for (const ElasticJoint& j : configured()) {
    const DiscreteDecoupledJoint d = discretize(decoupled_model(j), kPeriod);
    const double N = j.gear_ratio;
    std::vector<double> tau(600);
    std::vector<double> dist(600);
    for (std::size_t k = 0; k < tau.size(); ++k) {
      tau[k] = 0.1 * u(g);
      dist[k] = 2.0 * u(g);
    }
    const auto qm_tau = d.P_mu.filter(tau);
    const auto ql_tau = d.P_lu.filter(tau);
    const auto qm_d = d.P_md.filter(dist);
    const auto ql_d = d.P_ld.filter(dist);
    // x = [q_m, q̇_m, q_l, q̇_l].
    using V4 = Eigen::Vector4d;
    auto f = [&](const V4& x, double t, double dl) {
      const double spring = j.stiffness * (x(0) / N - x(2)) + j.joint_damping * (x(1) / N - x(3));
      return V4(x(1), (t - j.motor_damping * x(1) - spring / N) / j.motor_inertia, x(3),
                (dl - j.load_damping * x(3) + spring) / j.load_inertia);
    };
    V4 x = V4::Zero();
    const int sub = 200;
    const double dt = kPeriod / sub;
    double scale_m = 1e-12;
    double scale_l = 1e-12;
    for (std::size_t k = 0; k < tau.size(); ++k) {
      scale_m = std::max(scale_m, std::abs(x(0)));
      scale_l = std::max(scale_l, std::abs(x(2)));
      ASSERT_NEAR(qm_tau[k] + qm_d[k], x(0), 1e-7 * scale_m) << "sample " << k;
      ASSERT_NEAR(ql_tau[k] + ql_d[k], x(2), 1e-7 * scale_l) << "sample " << k;
      for (int i = 0; i < sub; ++i) {
        const V4 k1 = f(x, tau[k], dist[k]);
        const V4 k2 = f(x + dt / 2 * k1, tau[k], dist[k]);
        const V4 k3 = f(x + dt / 2 * k2, tau[k], dist[k]);
        const V4 k4 = f(x + dt * k3, tau[k], dist[k]);
        x += dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4);
      }
    }
  }
}

TEST(ElasticJoint, VelocityGainsAtDcFollowTheDampings) {
  for (const ElasticJoint& j : configured()) {
    const DecoupledJoint m = decoupled_model(j);
    const double N = j.gear_ratio;
    const double D = j.motor_damping + j.load_damping / (N * N);  // rigid, motor side
    EXPECT_TRUE(std::isinf(m.P_mu.dc_gain()));                    // position: an integrator
    EXPECT_NEAR(m.P_mu.times_s(1).dc_gain(), 1 / D, 1e-9 / D);    // q̇_m/τ_m
    EXPECT_NEAR(m.P_lu.times_s(1).dc_gain(), 1 / (N * D), 1e-9 / (N * D));          // q̇_l/τ_m
    EXPECT_NEAR(m.P_md.times_s(1).dc_gain(), 1 / (N * D), 1e-9 / (N * D));          // q̇_m/d_l
    EXPECT_NEAR(m.P_ld.times_s(1).dc_gain(), 1 / (N * N * D), 1e-9 / (N * N * D));  // q̇_l/d_l
    // At DC the gear is rigid: q_l = q_m / N.
    EXPECT_NEAR((m.P_lu * m.P_mu.inverse()).dc_gain(), 1 / N, 1e-12);
    EXPECT_DOUBLE_EQ(j.rigid_damping_motor_side(), D);
    // The paper's P_lu(s)s² and P_mu(s)s have lower relative order (torque ILC, eq. 26).
    EXPECT_EQ(m.P_mu.relative_degree(), 2);
    EXPECT_EQ(m.P_lu.relative_degree(), 3);
    EXPECT_EQ(m.P_ld.relative_degree(), 2);
    EXPECT_EQ(m.P_mu.times_s(1).relative_degree(), 1);
    EXPECT_EQ(m.P_lu.times_s(2).relative_degree(), 1);
  }
}

TEST(ElasticJoint, PolesAgainstTheParameters) {
  for (const ElasticJoint& j : configured()) {
    const DecoupledJoint m = decoupled_model(j);
    const double N2 = j.gear_ratio * j.gear_ratio;
    const double MmMn = j.motor_inertia * j.load_inertia;
    const auto p = m.P_mu.poles();
    ASSERT_EQ(p.size(), 4U);
    EXPECT_EQ(p[0], Complex(0, 0));  // exact integrator
    // Vieta on Δ(s)/s: Σp = −J_d/(M_m M_n), Πp = −K_J (D_m + D_l/N²)/(M_m M_n).
    const double Jd = j.motor_inertia * (j.joint_damping + j.load_damping) +
                      j.load_inertia * (j.joint_damping / N2 + j.motor_damping);
    const Complex sum = p[1] + p[2] + p[3];
    const Complex prod = p[1] * p[2] * p[3];
    EXPECT_NEAR(sum.real(), -Jd / MmMn, 1e-9 * Jd / MmMn);
    const double prod_expected = -j.stiffness * j.rigid_damping_motor_side() / MmMn;
    EXPECT_NEAR(prod.real(), prod_expected, 1e-7 * std::abs(prod_expected));
    // The slow real pole ≈ the rigid body's −D/J seen from the motor.
    const double rigid = -j.rigid_damping_motor_side() / j.rigid_inertia_motor_side();
    EXPECT_NEAR(p[1].real(), rigid, 0.02 * std::abs(rigid));
    EXPECT_EQ(p[1].imag(), 0.0);

    // Undamped: poles exactly {0, 0, ±jω_r} and zeros of P_mu exactly ±jω_a.
    const DecoupledJoint u = decoupled_model(undamped(j));
    const auto pu = u.P_mu.poles();
    const double wr = 2 * kPi * j.resonance_hz();
    const double wa = 2 * kPi * j.anti_resonance_hz();
    ASSERT_EQ(pu.size(), 4U);
    EXPECT_EQ(pu[0], Complex(0, 0));
    EXPECT_EQ(pu[1], Complex(0, 0));
    EXPECT_NEAR(std::abs(pu[2] - Complex(0, -wr)), 0, 1e-9 * wr);
    EXPECT_NEAR(std::abs(pu[3] - Complex(0, wr)), 0, 1e-9 * wr);
    const auto zu = u.P_mu.zeros();
    ASSERT_EQ(zu.size(), 2U);
    EXPECT_NEAR(std::abs(zu[1] - Complex(0, wa)), 0, 1e-9 * wa);
    // The frequency response has its notch there: P_mu(jω_a) = 0, the load locked.
    EXPECT_LT(std::abs(u.P_mu.frequency_response(j.anti_resonance_hz())),
              1e-9 * std::abs(u.P_mu.frequency_response(0.5 * j.anti_resonance_hz())));
  }
}

// default.yaml put the anti-resonances at 10/9/12/15/16/18 Hz and says the resonances
// land at about 14/18/17/16/16/18 Hz.
TEST(ElasticJoint, DefaultConfigAntiResonancesAndResonances) {
  const double anti[kJoints] = {10, 9, 12, 15, 16, 18};
  const double res[kJoints] = {14, 18, 17, 16, 16, 18};
  const auto joints = configured();
  for (std::size_t i = 0; i < joints.size(); ++i) {
    const ElasticJoint& j = joints[i];
    const DecoupledJoint m = decoupled_model(j);
    SCOPED_TRACE("joint " + std::to_string(i + 1));
    EXPECT_NEAR(j.anti_resonance_hz(), anti[i], 0.01);
    const Mode a = anti_resonance(m.P_mu);
    EXPECT_NEAR(a.frequency_hz, anti[i], 0.01);  // |zero| = √(K_J/M_n) exactly
    const double zeta_a =
        (j.joint_damping + j.load_damping) / (2 * std::sqrt(j.stiffness * j.load_inertia));
    EXPECT_NEAR(a.damping_ratio, zeta_a, 1e-9);
    EXPECT_NEAR(a.damping_ratio, 0.05, 0.005);  // "D_J gives 5 % damping"
    // The load side has no anti-resonance: P_lu's only zero is real (−K_J/D_J).
    EXPECT_TRUE(modes(m.P_lu.zeros()).empty());
    EXPECT_NEAR(j.resonance_hz(), res[i], 0.5);
    const Mode r = resonance(m.P_mu);
    EXPECT_NEAR(r.frequency_hz, j.resonance_hz(), 0.01 * j.resonance_hz());
    EXPECT_GT(r.frequency_hz, a.frequency_hz);  // the resonance lies above the anti-resonance
    // The same resonance in every transfer function (one denominator).
    EXPECT_NEAR(resonance(m.P_ld).frequency_hz, r.frequency_hz, 1e-9);
  }
}

TEST(ElasticJoint, DiscreteModelsAgreeWithContinuousBelow50Hz) {
  double worst_zoh = 0;
  double worst_tustin = 0;
  for (const ElasticJoint& j : configured()) {
    const DecoupledJoint m = decoupled_model(j);
    const DiscreteDecoupledJoint z = discretize(m, kPeriod);
    const DiscreteDecoupledJoint t = discretize(m, kPeriod, Discretization::kTustin);
    const TransferFunction* G[4] = {&m.P_mu, &m.P_lu, &m.P_md, &m.P_ld};
    const DiscreteTransferFunction* Z[4] = {&z.P_mu, &z.P_lu, &z.P_md, &z.P_ld};
    const DiscreteTransferFunction* Tu[4] = {&t.P_mu, &t.P_lu, &t.P_md, &t.P_ld};
    for (int k = 0; k < 4; ++k) {
      for (double f = 0.5; f <= 50.0; f += 0.25) {
        const Complex c = G[k]->frequency_response(f);
        // ZOH: the continuous response delayed by half a sample (the hold).
        const Complex hold = std::exp(Complex(0, -kPi * f * kPeriod));
        const double e_zoh = std::abs(Z[k]->frequency_response(f) / (c * hold) - 1.0);
        const double e_tustin = std::abs(Tu[k]->frequency_response(f) / c - 1.0);
        worst_zoh = std::max(worst_zoh, e_zoh);
        worst_tustin = std::max(worst_tustin, e_tustin);
        // Magnitudes agree within 1 % in both; phases within 1° of (delayed) continuous.
        EXPECT_NEAR(std::abs(Z[k]->frequency_response(f)) / std::abs(c), 1.0, 0.01) << f;
        EXPECT_NEAR(std::arg(Z[k]->frequency_response(f) / (c * hold)), 0.0, kPi / 180) << f;
      }
    }
  }
  RecordProperty("worst_zoh", std::to_string(worst_zoh));
  RecordProperty("worst_tustin", std::to_string(worst_tustin));
  std::cout << "below 50 Hz: worst |H/(G e^{-jwT/2}) - 1| (ZOH) = " << worst_zoh
            << ", worst |H/G - 1| (Tustin) = " << worst_tustin << '\n';
  EXPECT_LT(worst_zoh, 0.01);
  EXPECT_LT(worst_tustin, 0.05);
}

TEST(ElasticJoint, DiscretePolesAreTheMappedContinuousPoles) {
  for (const ElasticJoint& j : configured()) {
    const DecoupledJoint m = decoupled_model(j);
    const auto dz = discretize(m.P_mu, kPeriod);
    const auto pc = m.P_mu.poles();
    const auto pd = dz.poles();
    ASSERT_EQ(pd.size(), pc.size());
    for (const Complex& p : pc) {
      const Complex zp = std::exp(p * kPeriod);
      double best = 1e9;
      for (const Complex& q : pd) best = std::min(best, std::abs(q - zp));
      EXPECT_LT(best, 1e-9);
    }
    // Relative degree 2 adds one sampling zero near −1 (inside the unit circle here).
    const auto zz = dz.zeros();
    ASSERT_EQ(zz.size(), 3U);
    const auto sampling =
        std::find_if(zz.begin(), zz.end(), [](const Complex& q) { return q.real() < 0; });
    ASSERT_NE(sampling, zz.end());
    EXPECT_EQ(sampling->imag(), 0.0);
    EXPECT_NEAR(sampling->real(), -1.0, 0.01);
    EXPECT_LT(std::abs(*sampling), 1.0);
    // The other two are the continuous zeros (the anti-resonance) mapped nearly as e^{zT}.
    EXPECT_NEAR(modes(zz, kPeriod).front().frequency_hz, anti_resonance(m.P_mu).frequency_hz,
                0.01 * anti_resonance(m.P_mu).frequency_hz);
    const Mode r = resonance(m.P_mu);
    EXPECT_NEAR(modes(pd, kPeriod).front().frequency_hz, r.frequency_hz, 1e-6);
  }
}

TEST(ElasticJoint, RefusesNonPhysicalParameters) {
  config::JointConfig c = testing::default_config().joints[2];
  EXPECT_NO_THROW((void)ElasticJoint::from_config(c));
  c.elastic.stiffness = 0;
  try {
    (void)ElasticJoint::from_config(c);
    ADD_FAILURE();
  } catch (const std::invalid_argument& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("joint 'j3' (line "), std::string::npos) << what;
    EXPECT_NE(what.find("expected elastic.stiffness > 0 Nm/rad, found 0"), std::string::npos)
        << what;
  }
  c = testing::default_config().joints[0];
  c.elastic.motor_damping = -1;
  EXPECT_THROW((void)ElasticJoint::from_config(c), std::invalid_argument);
  config::RobotConfig five = testing::default_config();
  five.joints.pop_back();
  EXPECT_THROW((void)elastic_joints(five), std::invalid_argument);
}

}  // namespace
}  // namespace ilcan::model
