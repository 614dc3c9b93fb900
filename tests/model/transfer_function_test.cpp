// Polynomials and transfer functions: roots against constructed ones, discretizations against
// their closed forms, ZOH against the sampled-data (Poisson sum) frequency response and
// against the sampled step response, Tustin against the warped continuous response.
#include "ilcan/model/transfer_function.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <complex>
#include <limits>
#include <numbers>
#include <random>
#include <stdexcept>
#include <vector>

#include "model_test_util.hpp"

namespace ilcan::model {
namespace {

using Complex = std::complex<double>;
constexpr double kPi = std::numbers::pi;

void expect_poly_near(const Polynomial& a, const Polynomial& b, double tol) {
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) EXPECT_NEAR(a[i], b[i], tol) << "coefficient " << i;
}

// Every root of `expected` has a root of `found` within tol·max(1,|r|), with multiplicity.
void expect_same_roots(std::vector<Complex> found, const std::vector<Complex>& expected,
                       double tol) {
  ASSERT_EQ(found.size(), expected.size());
  for (const Complex& r : expected) {
    auto best = std::min_element(
        found.begin(), found.end(),
        [&](const Complex& a, const Complex& b) { return std::abs(a - r) < std::abs(b - r); });
    EXPECT_LT(std::abs(*best - r), tol * std::max(1.0, std::abs(r))) << "root " << r;
    found.erase(best);
  }
}

TEST(Polynomial, ArithmeticAndEvaluation) {
  EXPECT_EQ(poly::multiply({1, 2}, {1, -3}), (Polynomial{1, -1, -6}));
  EXPECT_EQ(poly::add({1, 0, 0}, {2, 3}), (Polynomial{1, 2, 3}));
  EXPECT_EQ(poly::trim({0, 0, 2, 1}), (Polynomial{2, 1}));
  EXPECT_EQ(poly::trim({0, 0}), (Polynomial{0}));
  EXPECT_EQ(poly::degree({0, 3, 0, 1}), 2);
  EXPECT_DOUBLE_EQ(poly::evaluate({2, -3, 1}, 4.0), 21.0);
  EXPECT_EQ(poly::evaluate({1, 0, 1}, Complex(0, 1)), Complex(0, 0));
  EXPECT_THROW((void)poly::roots({0, 0}), std::invalid_argument);
  EXPECT_THROW((void)poly::from_roots({Complex(1, 1)}), std::invalid_argument);
}

TEST(Polynomial, RootsOfConstructedPolynomials) {
  auto g = testing::rng(50);
  std::uniform_real_distribution<double> mag(-3, 3);  // decades
  std::uniform_real_distribution<double> u(-1, 1);
  for (std::uint64_t c = 0; c < testing::cases(); ++c) {
    std::vector<Complex> r;
    r.reserve(8);
    // A mechanical-looking set: poles at the origin, a real pole, lightly damped pairs.
    const int zeros_at_origin = static_cast<int>(c % 3);
    for (int i = 0; i < zeros_at_origin; ++i) r.emplace_back(0, 0);
    r.emplace_back(-std::pow(10.0, mag(g)), 0);
    const int pairs = 1 + static_cast<int>(c % 2);
    for (int i = 0; i < pairs; ++i) {
      const double wn = std::pow(10.0, 1 + mag(g) / 3);
      const double zeta = 0.01 + 0.3 * std::abs(u(g));
      r.emplace_back(-zeta * wn, wn * std::sqrt(1 - zeta * zeta));
      r.emplace_back(-zeta * wn, -wn * std::sqrt(1 - zeta * zeta));
    }
    const double lead = std::pow(10.0, mag(g));
    const Polynomial p = poly::from_roots(r, lead);
    const auto found = poly::roots(p);
    expect_same_roots(found, r, 1e-7);
    // Conjugate pairs are exact.
    for (const Complex& z : found) {
      if (z.imag() != 0) {
        EXPECT_NE(std::find(found.begin(), found.end(), std::conj(z)), found.end());
      }
    }
  }
}

TEST(TransferFunction, TimesSCancelsAndDcGains) {
  const TransferFunction g({2.0, 6.0}, {1.0, 3.0, 2.0, 0.0});  // (2s+6)/(s(s+1)(s+2))
  EXPECT_EQ(g.relative_degree(), 2);
  EXPECT_TRUE(std::isinf(g.dc_gain()) && g.dc_gain() > 0);
  const TransferFunction gs = g.times_s(1);
  EXPECT_EQ(gs.den(), (Polynomial{1.0, 3.0, 2.0}));
  EXPECT_DOUBLE_EQ(gs.dc_gain(), 3.0);
  EXPECT_EQ(gs.times_s(-1).den(), g.den());
  const TransferFunction one = g * g.inverse();
  EXPECT_NEAR(std::abs(one.frequency_response(3.7) - 1.0), 0.0, 1e-12);
  EXPECT_NEAR(std::abs((2.0 * g).frequency_response(1.0) - 2.0 * g.frequency_response(1.0)), 0,
              1e-15);
  EXPECT_DOUBLE_EQ(g.normalized().den().front(), 1.0);
  EXPECT_THROW(TransferFunction({1.0}, {0.0, 0.0}), std::invalid_argument);
  EXPECT_THROW(TransferFunction({std::numeric_limits<double>::quiet_NaN()}, {1.0}),
               std::invalid_argument);
}

TEST(TransferFunction, ModesOfALightlyDampedPair) {
  const double wn = 2 * kPi * 12.0;
  const double zeta = 0.05;
  const TransferFunction g({wn * wn}, {1.0, 2 * zeta * wn, wn * wn});
  const auto m = modes(g.poles());
  ASSERT_EQ(m.size(), 1U);
  EXPECT_NEAR(m[0].frequency_hz, 12.0, 1e-12);
  EXPECT_NEAR(m[0].damping_ratio, zeta, 1e-12);
  const auto d = discretize(g, 1e-3);
  const auto md = modes(d.poles(), 1e-3);
  ASSERT_EQ(md.size(), 1U);
  EXPECT_NEAR(md[0].frequency_hz, 12.0, 1e-9);  // ZOH maps poles exactly
  EXPECT_NEAR(md[0].damping_ratio, zeta, 1e-9);
}

TEST(Discretize, ZohClosedForms) {
  const double T = 1e-3;
  // 1/s² → T²/2 (z+1)/(z−1)².
  const auto d2 = discretize(TransferFunction({1.0}, {1.0, 0.0, 0.0}), T);
  expect_poly_near(d2.num(), {T * T / 2, T * T / 2}, 1e-18);
  expect_poly_near(d2.den(), {1.0, -2.0, 1.0}, 0.0);
  EXPECT_EQ(d2.relative_degree(), 1);
  // a/(s+a) → (1−e^{−aT})/(z−e^{−aT}).
  const double a = 37.0;
  const double e = std::exp(-a * T);
  const auto d1 = discretize(TransferFunction({a}, {1.0, a}), T);
  expect_poly_near(d1.num(), {1 - e}, 1e-15);
  expect_poly_near(d1.den(), {1.0, -e}, 1e-15);
  EXPECT_NEAR(d1.dc_gain(), 1.0, 1e-12);
  // A biproper G keeps its direct term: (s+2)/(s+1) → 1 + (1−e^{−T})/(z−e^{−T})·1.
  const auto d0 = discretize(TransferFunction({1.0, 2.0}, {1.0, 1.0}), T);
  EXPECT_NEAR(d0.num()[0], 1.0, 1e-15);
  EXPECT_NEAR(d0.dc_gain(), 2.0, 1e-12);
}

TEST(Discretize, TustinClosedForms) {
  const double T = 1e-3;
  // 1/s → T/2 (z+1)/(z−1).
  const auto d = discretize(TransferFunction({1.0}, {1.0, 0.0}), T, Discretization::kTustin);
  expect_poly_near(d.num(), {T / 2, T / 2}, 1e-18);
  expect_poly_near(d.den(), {1.0, -1.0}, 1e-15);
  // Prewarped: exact at the chosen frequency.
  const TransferFunction g({1.0}, {1.0, 2 * 0.02 * 2 * kPi * 80, std::pow(2 * kPi * 80, 2)});
  const auto w = discretize(g, T, Discretization::kTustin, 80.0);
  EXPECT_LT(std::abs(w.frequency_response(80.0) / g.frequency_response(80.0) - 1.0), 1e-9);
  EXPECT_THROW((void)discretize(g, T, Discretization::kTustin, 500.0), std::invalid_argument);
  EXPECT_THROW((void)discretize(TransferFunction({1.0, 0.0}, {1.0}), T), std::invalid_argument);
  EXPECT_THROW((void)discretize(g, 0.0), std::invalid_argument);
}

// The ZOH equivalent's frequency response, from the continuous one by Poisson summation of the
// sampled step response: H(e^{jωT}) = (1 − e^{−jωT})/T · Σ_k G(jω_k)/(jω_k), ω_k = ω + k 2π/T.
Complex zoh_by_poisson_sum(const TransferFunction& g, double f_hz, double T, int terms) {
  const double w = 2 * kPi * f_hz;
  const double ws = 2 * kPi / T;
  Complex sum = 0;
  for (int k = -terms; k <= terms; ++k) {
    const Complex s(0, w + k * ws);
    sum += g(s) / s;
  }
  return (1.0 - std::exp(Complex(0, -w * T))) / T * sum;
}

TEST(Discretize, ZohMatchesThePoissonSumOfTheContinuousResponse) {
  const double T = 1e-3;
  auto g = testing::rng(51);
  std::uniform_real_distribution<double> u(0, 1);
  for (int c = 0; c < 20; ++c) {
    // Integrator, real pole, lightly damped pair, a zero: the shape of P_mu and P_lu.
    const double p = 0.2 + 50 * u(g);
    const double wn = 2 * kPi * (5 + 60 * u(g));
    const double zeta = 0.02 + 0.2 * u(g);
    const Polynomial den =
        poly::multiply(poly::multiply({1.0, 0.0}, {1.0, p}), {1.0, 2 * zeta * wn, wn * wn});
    const Polynomial num =
        c % 2 != 0 ? Polynomial{1.0, 2 * 0.1 * wn, 0.7 * wn * wn} : Polynomial{wn * wn * 3.0};
    const TransferFunction G(num, den);
    const auto H = discretize(G, T);
    for (double f : {0.5, 3.0, 10.0, 25.0, 60.0, 150.0, 333.0, 480.0}) {
      const Complex expected = zoh_by_poisson_sum(G, f, T, 20000);
      ASSERT_LT(std::abs(H.frequency_response(f) - expected), 1e-6 * std::abs(expected))
          << "f " << f << " case " << c;
    }
  }
}

// Step invariance in the time domain: H driven by a held sequence equals the continuous
// response at the sample instants, the latter by RK4 of the controllable canonical form
// with 100 sub-steps per sample.
TEST(Discretize, ZohReproducesTheSampledResponseToHeldInputs) {
  const double T = 1e-3;
  const double wn = 2 * kPi * 15;
  const double zeta = 0.05;
  // G = (s + 40)·wn²/40 / (s (s² + 2ζωn s + ωn²)).
  const Polynomial den = poly::multiply({1.0, 0.0}, {1.0, 2 * zeta * wn, wn * wn});
  const Polynomial num = {wn * wn / 40, wn * wn};
  const TransferFunction G(num, den);
  const auto H = discretize(G, T);
  auto g = testing::rng(52);
  std::uniform_real_distribution<double> u(-1, 1);
  std::vector<double> in(400);
  for (auto& x : in) x = u(g);
  const std::vector<double> out = H.filter(in);
  // ξ''' + a2 ξ'' + a1 ξ' = u, y = num(d/dt) ξ.
  const double a2 = den[1];
  const double a1 = den[2];
  Eigen::Vector3d x = Eigen::Vector3d::Zero();
  auto f = [&](const Eigen::Vector3d& s, double uk) {
    return Eigen::Vector3d(s(1), s(2), uk - a2 * s(2) - a1 * s(1));
  };
  const int sub = 100;
  const double dt = T / sub;
  for (std::size_t k = 0; k < in.size(); ++k) {
    const double y = num[0] * x(1) + num[1] * x(0);
    ASSERT_NEAR(out[k], y, 1e-9 * (1 + std::abs(y))) << "sample " << k;
    for (int i = 0; i < sub; ++i) {
      const Eigen::Vector3d k1 = f(x, in[k]);
      const Eigen::Vector3d k2 = f(x + dt / 2 * k1, in[k]);
      const Eigen::Vector3d k3 = f(x + dt / 2 * k2, in[k]);
      const Eigen::Vector3d k4 = f(x + dt * k3, in[k]);
      x += dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4);
    }
  }
}

TEST(Discretize, TustinIsTheWarpedContinuousResponse) {
  const double T = 1e-3;
  const double wn = 2 * kPi * 40;
  const TransferFunction G({1.0, 5.0}, poly::multiply({1.0, 0.0}, {1.0, 0.1 * wn, wn * wn}));
  const auto H = discretize(G, T, Discretization::kTustin);
  for (double f : {0.3, 5.0, 40.0, 100.0, 400.0}) {
    const double w_warped = 2 / T * std::tan(kPi * f * T);
    const Complex expected = G(Complex(0, w_warped));
    EXPECT_LT(std::abs(H.frequency_response(f) - expected), 1e-8 * std::abs(expected)) << f;
  }
}

TEST(DiscreteTransferFunction, FilterIsTheDifferenceEquation) {
  // y(k) = 0.5 y(k−1) + u(k−1): H = 1/(z − 0.5).
  const DiscreteTransferFunction H({1.0}, {1.0, -0.5}, 0.01);
  const std::vector<double> u = {1, 0, 0, 2, 0};
  const auto y = H.filter(u);
  const std::vector<double> expected = {0, 1, 0.5, 0.25, 2.125};
  for (std::size_t k = 0; k < u.size(); ++k) EXPECT_DOUBLE_EQ(y[k], expected[k]);
  EXPECT_THROW((void)DiscreteTransferFunction({1.0, 0.0}, {1.0}, 0.01).filter(u),
               std::invalid_argument);
  EXPECT_THROW(DiscreteTransferFunction({1.0}, {1.0}, -1.0), std::invalid_argument);
  EXPECT_NEAR(H.dc_gain(), 2.0, 1e-15);
  ASSERT_EQ(H.poles().size(), 1U);
  EXPECT_NEAR(H.poles()[0].real(), 0.5, 1e-15);
}

}  // namespace
}  // namespace ilcan::model
