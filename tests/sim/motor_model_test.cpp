// First-order motor: its exact step against a fine numerical integration (oracle), step-size
// independence, energy balance, the undamped case, parameter checks.
#include "ilcan/sim/motor_model.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>

#include "test_options.hpp"

namespace ilcan::sim {
namespace {

//! Classic RK4 on J·w' = tau − b·w, q' = w with n sub-steps (the oracle).
void rk4(double J, double b, double tau, double dt, int n, double& q, double& w) {
  const double h = dt / n;
  const auto f = [&](double ww) { return (tau - b * ww) / J; };
  for (int i = 0; i < n; ++i) {
    const double k1w = f(w), k1q = w;
    const double k2w = f(w + 0.5 * h * k1w), k2q = w + 0.5 * h * k1w;
    const double k3w = f(w + 0.5 * h * k2w), k3q = w + 0.5 * h * k2w;
    const double k4w = f(w + h * k3w), k4q = w + h * k3w;
    w += h / 6.0 * (k1w + 2 * k2w + 2 * k3w + k4w);
    q += h / 6.0 * (k1q + 2 * k2q + 2 * k3q + k4q);
  }
}

TEST(FirstOrderMotor, MatchesAFineIntegration) {
  std::mt19937_64 rng(ilcan::test::seed());
  std::uniform_real_distribution<double> J(1e-5, 1e-2), b(0.0, 1e-1), tau(-5.0, 5.0),
      dt(1e-5, 2e-2), w0(-100.0, 100.0);
  for (std::uint64_t n = 0; n < ilcan::test::count(); ++n) {
    const double Jv = J(rng), bv = b(rng), tv = tau(rng), dv = dt(rng), wv = w0(rng);
    FirstOrderMotor m({Jv, bv, 0.5, wv});
    m.apply_torque(tv, dv);
    double q = 0.5, w = wv;
    rk4(Jv, bv, tv, dv, 2000, q, w);
    const double scale = 1.0 + std::abs(w);
    ASSERT_NEAR(m.velocity_rad_s(), w, 1e-9 * scale) << "J " << Jv << " b " << bv << " dt " << dv;
    ASSERT_NEAR(m.position_rad(), q, 1e-9 * (1.0 + std::abs(q))) << "J " << Jv << " b " << bv;
  }
}

TEST(FirstOrderMotor, OneLongStepEqualsManyShortOnes) {
  FirstOrderMotor a({2e-4, 3e-3, 0.0, 10.0});
  FirstOrderMotor c({2e-4, 3e-3, 0.0, 10.0});
  a.apply_torque(0.7, 1.0);
  for (int i = 0; i < 1000; ++i) c.apply_torque(0.7, 1e-3);
  EXPECT_NEAR(a.velocity_rad_s(), c.velocity_rad_s(), 1e-9);
  EXPECT_NEAR(a.position_rad(), c.position_rad(), 1e-9);
  EXPECT_NEAR(a.velocity_rad_s(), 0.7 / 3e-3, 1e-4) << "15 time constants: within e^-15";
}

// Work in = kinetic energy gained + energy dissipated (trapezoid of b·w^2 over fine steps).
TEST(FirstOrderMotor, EnergyBalance) {
  const double J = 1e-4, b = 2e-3, tau = 0.3;
  FirstOrderMotor m({J, b, 0.0, -20.0});
  double work = 0.0, loss = 0.0;
  const double h = 1e-6;
  for (int i = 0; i < 200'000; ++i) {
    const double q0 = m.position_rad(), w0 = m.velocity_rad_s();
    m.apply_torque(tau, h);
    work += tau * (m.position_rad() - q0);
    loss += b * 0.5 * (w0 * w0 + m.velocity_rad_s() * m.velocity_rad_s()) * h;
  }
  const double dE = 0.5 * J * (m.velocity_rad_s() * m.velocity_rad_s() - 400.0);
  EXPECT_NEAR(work, dE + loss, 1e-6 * (std::abs(work) + 1.0));
}

TEST(FirstOrderMotor, UndampedIsConstantAcceleration) {
  FirstOrderMotor m({1e-3, 0.0, 1.0, 2.0});
  m.apply_torque(0.5, 0.1);  // a = 500 rad/s^2
  EXPECT_DOUBLE_EQ(m.velocity_rad_s(), 2.0 + 50.0);
  EXPECT_DOUBLE_EQ(m.position_rad(), 1.0 + 0.2 + 0.5 * 500.0 * 0.01);
  m.apply_torque(1.0, 0.0);  // no time: nothing
  m.apply_torque(1.0, -1.0);
  m.apply_torque(std::nan(""), 1.0);
  EXPECT_DOUBLE_EQ(m.velocity_rad_s(), 52.0);
}

TEST(FirstOrderMotor, RejectsBadParameters) {
  EXPECT_THROW(FirstOrderMotor({0.0, 1e-3, 0.0, 0.0}), std::invalid_argument);
  EXPECT_THROW(FirstOrderMotor({1e-4, -1e-3, 0.0, 0.0}), std::invalid_argument);
  EXPECT_THROW(FirstOrderMotor({1e-4, 1e-3, std::numeric_limits<double>::infinity(), 0.0}),
               std::invalid_argument);
  try {
    FirstOrderMotor({-1.0, 0.0, 0.0, 0.0});
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("expected inertia_kg_m2 > 0"), std::string::npos);
  }
}

}  // namespace
}  // namespace ilcan::sim
