// The discrete PID against its analytic discrete responses (derived from C(z) in pid.hpp, term
// by term), against the frequency response of the derivative filter, and its anti-windup and
// clamp rules.
#include "ilcan/control/pid.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <complex>
#include <limits>
#include <numbers>
#include <random>
#include <string>
#include <type_traits>
#include <vector>

#include "ilcan/config/robot_config.hpp"
#include "test_options.hpp"

using ilcan::config::PidGains;
using ilcan::control::Pid;
using ilcan::control::PidStatus;

namespace {

constexpr double kT = 1e-3;  // [s]

// The contract of the real-time path.
static_assert(noexcept(std::declval<Pid&>().step(0.0, 0.0, 0.0)));
static_assert(noexcept(std::declval<Pid&>().reset()));
static_assert(noexcept(std::declval<const Pid&>().status()));
static_assert(std::is_nothrow_copy_constructible_v<Pid>);
static_assert(std::is_nothrow_move_assignable_v<Pid>);
static_assert(std::is_trivially_copyable_v<Pid>);
static_assert(std::is_nothrow_default_constructible_v<Pid>);

// 1e-12, relative once the value exceeds 1.
void expect_close(double got, double want, int k) {
  EXPECT_NEAR(got, want, 1e-12 * std::max(1.0, std::abs(want))) << "sample " << k;
}

// tau of the derivative filter from the specification: first order at f_d [Hz].
double tau_of(double f_hz) { return 1.0 / (2.0 * std::numbers::pi * f_hz); }

PidGains gains(double kp, double ki, double kd, double f_hz = 200, double i_lim = 1e9) {
  return PidGains{kp, ki, kd, f_hz, i_lim};
}

// Step response: sample 0 at zero error, a reference step of A from sample 1 on (measured 0).
// e_k = A for k >= 1, E(z) = A z^-1 / (1 - z^-1).

TEST(Pid, ProportionalStepMatchesAnalytic) {
  // P: U(z) = kp E(z)  =>  u_k = kp A, k >= 1.
  const double kp = 3.37;
  const double A = 0.25;
  Pid pid(gains(kp, 0, 0), kT, 1e9);
  EXPECT_EQ(pid.step(0, 0), 0.0);
  for (int k = 1; k <= 2000; ++k) expect_close(pid.step(A, 0), kp * A, k);
  EXPECT_EQ(pid.status(), PidStatus::kOk);
}

TEST(Pid, ProportionalIntegralStepMatchesAnalytic) {
  // PI: U(z) = (kp + ki T / (1 - z^-1)) E(z)
  //  => u_k = kp A + ki T A k, k >= 1 (the backward-Euler integral includes the current error).
  const double kp = 6.89;
  const double ki = 32.5;
  const double A = -0.125;
  Pid pid(gains(kp, ki, 0), kT, 1e9);
  EXPECT_EQ(pid.step(0, 0), 0.0);
  for (int k = 1; k <= 2000; ++k) expect_close(pid.step(A, 0), kp * A + ki * kT * A * k, k);
}

TEST(Pid, FilteredDerivativeStepMatchesAnalytic) {
  // D: U(z) = kd (1 - z^-1) / ((tau + T) - tau z^-1) E(z) = kd A z^-1 / ((tau + T) - tau z^-1)
  //  => u_k = kd A / (tau + T) * (tau / (tau + T))^(k - 1), k >= 1.
  for (const double f_hz : {20.0, 200.0, 1000.0, 1e5}) {
    const double kd = 0.143;
    const double A = 0.01;
    const double tau = tau_of(f_hz);
    Pid pid(gains(0, 0, kd, f_hz), kT, 1e9);
    EXPECT_EQ(pid.step(0, 0), 0.0);
    for (int k = 1; k <= 500; ++k) {
      const double want = kd * A / (tau + kT) * std::pow(tau / (tau + kT), k - 1);
      expect_close(pid.step(A, 0), want, k);
    }
    EXPECT_NEAR(pid.filter_pole(), tau / (tau + kT), 1e-15);
  }
}

TEST(Pid, FilteredDerivativeOfARampConvergesToKdTimesSlope) {
  // e_k = s T k:  E(z) = s T z^-1 / (1 - z^-1)^2  =>  u_k = kd s (1 - a^k),  a = tau/(tau+T).
  const double kd = 0.293;
  const double s = 2.0;  // [rad/s]
  const double a = tau_of(200) / (tau_of(200) + kT);
  Pid pid(gains(0, 0, kd), kT, 1e9);
  EXPECT_EQ(pid.step(0, 0), 0.0);
  for (int k = 1; k <= 1000; ++k)
    expect_close(pid.step(s * kT * k, 0), kd * s * (1 - std::pow(a, k)), k);
}

TEST(Pid, DerivativeFilterMatchesItsFrequencyResponse) {
  // In steady state a sinusoidal error e_k = sin(w T k) gives |D| sin(w T k + arg D), with
  // D = kd (1 - z^-1) / ((tau + T) - tau z^-1) at z = exp(j w T). Transients decay as a^k.
  const double kd = 0.0966;
  const double tau = tau_of(200);
  for (const double f : {1.0, 50.0, 200.0, 450.0}) {
    const double w = 2 * std::numbers::pi * f;
    const std::complex<double> zi = std::exp(std::complex<double>(0, -w * kT));
    const std::complex<double> D = kd * (1.0 - zi) / ((tau + kT) - tau * zi);
    Pid pid(gains(0, 0, kd), kT, 1e9);
    (void)pid.step(0, 0);  // e_0 = sin(0) = 0 primes the previous error exactly
    for (int k = 1; k <= 400; ++k) {
      const double u = pid.step(std::sin(w * kT * k), 0);
      if (k > 200) {
        EXPECT_NEAR(u, std::abs(D) * std::sin(w * kT * k + std::arg(D)),
                    1e-12 * std::max(1.0, std::abs(D)))
            << f << " Hz";
      }
    }
  }
}

TEST(Pid, FullPidIsTheSumOfItsTermsOverSeededGains) {
  // Superposition of the three analytic step responses above, for random gains, steps and
  // feedforward: u_k = kp A + ki T A k + kd A/(tau+T) a^(k-1) + ff.
  std::mt19937_64 rng(ilcan::test::seed());
  std::uniform_real_distribution<double> U(0.0, 1.0);
  const std::uint64_t cases = std::min<std::uint64_t>(ilcan::test::count(), 2000);
  for (std::uint64_t c = 0; c < cases; ++c) {
    const double kp = 10 * U(rng);
    const double ki = 50 * U(rng);
    const double kd = 0.5 * U(rng);
    const double f = 1 + 1000 * U(rng);
    const double A = 2 * U(rng) - 1;
    const double ff = 4 * U(rng) - 2;
    const double tau = tau_of(f);
    const double a = tau / (tau + kT);
    Pid pid(gains(kp, ki, kd, f), kT, 1e9);
    expect_close(pid.step(0, 0, ff), ff, 0);
    for (int k = 1; k <= 200; ++k) {
      const double want = kp * A + ki * kT * A * k + kd * A / (tau + kT) * std::pow(a, k - 1) + ff;
      const double got = pid.step(A, 0, ff);
      ASSERT_NEAR(got, want, 1e-12 * std::max(1.0, std::abs(want)))
          << "case " << c << " sample " << k << " kp " << kp << " ki " << ki << " kd " << kd
          << " f " << f;
    }
  }
}

TEST(Pid, FirstStepAfterResetHasNoDerivativeKick) {
  Pid pid(gains(0, 0, 1.0), kT, 1e9);
  EXPECT_EQ(pid.step(0.5, 0), 0.0);  // a standing error: no previous sample, no kick
  EXPECT_EQ(pid.step(0.5, 0), 0.0);
  pid.reset();
  EXPECT_EQ(pid.step(-0.3, 0), 0.0);
}

TEST(Pid, ErrorIsReferenceMinusMeasured) {
  Pid pid(gains(2.0, 0, 0), kT, 1e9);
  EXPECT_DOUBLE_EQ(pid.step(1.0, 0.25), 1.5);
  EXPECT_DOUBLE_EQ(pid.terms().error_rad, 0.75);
  EXPECT_DOUBLE_EQ(pid.step(0.0, 0.5), -1.0);
}

TEST(Pid, IntegralIsClampedAtItsLimit) {
  const double i_lim = 2.0;
  Pid pid(gains(0, 100, 0, 200, i_lim), kT, 1e9);
  for (int k = 0; k < 1000; ++k) (void)pid.step(1.0, 0);  // ki T e = 0.1 per step
  EXPECT_DOUBLE_EQ(pid.integral_Nm(), i_lim);
  EXPECT_TRUE(pid.terms().integral_limited);
  EXPECT_EQ(pid.status(), PidStatus::kOk);
  // Comes straight off the limit when the error reverses (no hidden state beyond it).
  EXPECT_NEAR(pid.step(-1.0, 0), i_lim - 0.1, 1e-12);
  EXPECT_FALSE(pid.terms().integral_limited);
  // A zero limit disables the integral action.
  Pid no_i(gains(1, 100, 0, 200, 0.0), kT, 1e9);
  for (int k = 0; k < 10; ++k) EXPECT_DOUBLE_EQ(no_i.step(1.0, 0), 1.0);
}

TEST(Pid, IntegratorStopsGrowingWhileTheOutputIsClamped) {
  // The integral limit (100 Nm) is far above u_max (5 Nm): only conditional integration can
  // keep the integral from winding up.
  const double u_max = 5.0;
  Pid pid(gains(1.0, 10.0, 0, 200, 100.0), kT, u_max);
  // e = 1: p = 1, the integral climbs 0.01 Nm per step until the output reaches u_max.
  double i_at_clamp = 0;
  int clamped_at = -1;
  for (int k = 0; k < 10'000; ++k) {
    const double u = pid.step(1.0, 0);
    EXPECT_LE(u, u_max);
    if (clamped_at < 0 && pid.terms().integration_held) {
      clamped_at = k;
      i_at_clamp = pid.integral_Nm();
    }
    if (clamped_at >= 0) {
      EXPECT_EQ(pid.integral_Nm(), i_at_clamp) << "integral grew while clamped, step " << k;
      EXPECT_TRUE(pid.terms().integration_held);
    }
  }
  // Reached after (u_max - p) / (ki T e) = 400 steps; the integral stays below u_max - p.
  EXPECT_NEAR(clamped_at, 400, 1);
  EXPECT_LE(i_at_clamp, u_max - 1.0 + 1e-12);
  EXPECT_GT(i_at_clamp, u_max - 1.0 - 0.011);

  // Recovery: with the error reversed the output leaves the clamp on the first step (a wound-up
  // integral of 100 Nm would have held it there for 9600 steps).
  const double u = pid.step(-1.0, 0);
  EXPECT_LT(u, u_max - 1.5);
  EXPECT_EQ(pid.status(), PidStatus::kOk);
}

TEST(Pid, ProportionalSaturationHoldsTheIntegralAtZero) {
  Pid pid(gains(1.0, 10.0, 0, 200, 100.0), kT, 5.0);
  for (int k = 0; k < 100'000; ++k) EXPECT_EQ(pid.step(10.0, 0), 5.0);
  EXPECT_EQ(pid.integral_Nm(), 0.0);
  EXPECT_EQ(pid.status(), PidStatus::kSaturated);
  const double u = pid.step(-1.0, 0);  // recovery within one step
  EXPECT_NEAR(u, -1.0 - 0.01, 1e-12);
  EXPECT_EQ(pid.status(), PidStatus::kOk);
}

TEST(Pid, IntegrationThatPullsOutOfTheClampIsKept) {
  // The feedforward alone clamps the output; a negative error must still integrate down.
  Pid pid(gains(0.0, 10.0, 0, 200, 100.0), kT, 5.0);
  for (int k = 1; k <= 100; ++k) {
    EXPECT_EQ(pid.step(-1.0, 0, 20.0), 5.0);
    EXPECT_FALSE(pid.terms().integration_held);
    EXPECT_NEAR(pid.integral_Nm(), -0.01 * k, 1e-12);
  }
}

TEST(Pid, OutputIsClampedToTheLimitOverSeededInputs) {
  std::mt19937_64 rng(ilcan::test::seed() + 1);
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  const double u_max = 36.0;
  Pid pid(gains(3.37, 15.9, 0.143, 200, 6.0), kT, u_max);
  const std::uint64_t steps = std::max<std::uint64_t>(ilcan::test::count() * 100, 100'000);
  std::uint64_t saturated = 0;
  for (std::uint64_t k = 0; k < steps; ++k) {
    const double u = pid.step(20 * U(rng), 20 * U(rng), 40 * U(rng));
    ASSERT_LE(std::abs(u), u_max);
    ASSERT_LE(std::abs(pid.integral_Nm()), 6.0);
    if (pid.saturated()) {
      ++saturated;
      ASSERT_EQ(std::abs(u), u_max);
      ASSERT_GT(std::abs(pid.terms().unclamped_Nm), u_max);
    } else {
      ASSERT_EQ(u, pid.terms().unclamped_Nm);
    }
  }
  EXPECT_GT(saturated, 0U);
  EXPECT_LT(saturated, steps);
  Pid ff_only(gains(0, 0, 0), kT, u_max);
  EXPECT_EQ(ff_only.step(0, 0, 100.0), u_max);
  EXPECT_EQ(ff_only.status(), PidStatus::kSaturated);
  EXPECT_EQ(ff_only.step(0, 0, -100.0), -u_max);
  EXPECT_EQ(ff_only.step(0, 0, 35.0), 35.0);
  EXPECT_EQ(ff_only.status(), PidStatus::kOk);
}

TEST(Pid, NonFiniteInputGivesZeroAndLeavesTheStateAlone) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  Pid a(gains(3, 20, 0.1), kT, 36);
  Pid b = a;
  for (int k = 0; k < 50; ++k) {
    const double r = 0.01 * k;
    (void)a.step(r, 0);
    (void)b.step(r, 0);
    if (k == 20) {
      EXPECT_EQ(b.step(nan, 0), 0.0);
      EXPECT_EQ(b.status(), PidStatus::kNonFinite);
      EXPECT_EQ(b.step(0, inf), 0.0);
      EXPECT_EQ(b.step(0, 0, -inf), 0.0);
      EXPECT_EQ(b.status(), PidStatus::kNonFinite);
    }
  }
  EXPECT_EQ(a.step(1, 0), b.step(1, 0));  // bit for bit
}

TEST(Pid, ResetRepeatsTheRunBitForBit) {
  Pid pid(gains(3, 20, 0.1, 150, 2), kT, 10);
  std::vector<double> first;
  first.reserve(300);
  for (int k = 0; k < 300; ++k) first.push_back(pid.step(std::sin(0.05 * k), 0.1, 0.5));
  pid.reset();
  EXPECT_EQ(pid.integral_Nm(), 0.0);
  for (int k = 0; k < 300; ++k)
    ASSERT_EQ(pid.step(std::sin(0.05 * k), 0.1, 0.5), first[static_cast<std::size_t>(k)]);
}

TEST(Pid, DefaultConstructedOutputsZero) {
  Pid pid;
  EXPECT_EQ(pid.step(1, 0, 5), 0.0);
  EXPECT_EQ(pid.status(), PidStatus::kSaturated);
}

void expect_invalid(const PidGains& g, double T, double u_max, const std::string& needle) {
  try {
    Pid pid(g, T, u_max);
    FAIL() << "expected std::invalid_argument mentioning " << needle;
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

TEST(Pid, ConstructionRefusesBadParametersWithExpectedAndFound) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  expect_invalid(gains(1, 1, 1), 0.0, 1, "period_s: expected a finite period > 0 s, found 0");
  expect_invalid(gains(1, 1, 1), nan, 1, "period_s");
  expect_invalid(gains(1, 1, 1), kT, -2,
                 "output_limit_Nm: expected a finite limit > 0 Nm, found -2");
  expect_invalid(gains(-1, 1, 1), kT, 1, "pid.kp: expected a finite gain >= 0 Nm/rad, found -1");
  expect_invalid(gains(1, nan, 1), kT, 1, "pid.ki");
  expect_invalid(gains(1, 1, -0.5), kT, 1, "pid.kd");
  expect_invalid(gains(1, 1, 1, 0.0), kT, 1,
                 "pid.derivative_filter_hz: expected a finite cut-off > 0 Hz");
  expect_invalid(gains(1, 1, 1, 200, -1), kT, 1, "pid.integral_limit_Nm");
}

TEST(Pid, ForJointClampsAtTheTorqueLimitAndNamesTheJoint) {
  const auto cfg =
      ilcan::config::load_robot_config(std::string(ILCAN_SOURCE_DIR) + "/config/default.yaml");
  for (const auto& j : cfg.joints) {
    const Pid pid = Pid::for_joint(j, cfg.control_period_us * 1e-6);
    EXPECT_EQ(pid.output_limit_Nm(), j.limits.torque_Nm);
    EXPECT_EQ(pid.gains().kp, j.pid.kp);
    EXPECT_DOUBLE_EQ(pid.period_s(), 1e-3);
  }
  auto j = cfg.joints.at(1);
  j.limits.torque_Nm = 0;
  try {
    (void)Pid::for_joint(j, 1e-3);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("joint 'j2'"), std::string::npos) << e.what();
  }
}

// A controlled halt replaces the table's reference by the position the robot stopped at: the
// error jumps from e to ~0. Without rebase() the derivative turns that jump into a kick of
// b·e (b = kd/(τ+T)); with it, the derivative sees only the motion.
TEST(Pid, RebaseRemovesTheDerivativeKickOfAReferenceSwitch) {
  const PidGains g = gains(0.0, 0.0, 0.143, 200);
  Pid plain(g, kT, 1e6), rebased(g, kT, 1e6);
  for (int k = 0; k < 50; ++k) {  // tracking with a steady error of 0.02 rad
    plain.step(1.0 + 0.001 * k, 0.98 + 0.001 * k);
    rebased.step(1.0 + 0.001 * k, 0.98 + 0.001 * k);
  }
  const double q = 0.98 + 0.05;  // the hold reference: where the robot is now
  rebased.rebase(q - q);
  const double kick = plain.step(q, q);
  const double smooth = rebased.step(q, q);
  const double b = 0.143 / (tau_of(200) + kT);
  EXPECT_NEAR(kick - smooth, -b * 0.02, 1e-9);  // the kick plain got and rebased did not
  EXPECT_LT(std::abs(smooth), 0.05 * std::abs(kick));
}

// After k skipped periods the integral grows over the time that really passed.
TEST(Pid, ElapsedPeriodsScaleTheIntegral) {
  const PidGains g = gains(0.0, 10.0, 0.0, 200);
  Pid one(g, kT, 1e6), three(g, kT, 1e6);
  for (int k = 0; k < 3; ++k) one.step(0.1, 0.0);
  three.step(0.1, 0.0, 0.0, 3.0);
  EXPECT_NEAR(three.integral_Nm(), one.integral_Nm(), 1e-15);
  EXPECT_NEAR(three.integral_Nm(), 10.0 * 3 * kT * 0.1, 1e-15);
}

}  // namespace
