// Zero-phase Q filter: its design against the prewarped analog Butterworth |H|² = 1/(1 + Ω⁴),
// zero phase and magnitude |Q1|² measured on sinusoids, unity DC, and the boundary-value edge
// policy against a plain forward-backward run over a very long explicit padding.
#include "ilcan/ilc/q_filter.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <stdexcept>
#include <vector>

#include "ilc_test_util.hpp"
#include "ilcan/model/transfer_function.hpp"

namespace ilcan::ilc {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kT = 1e-3;

TEST(ZeroPhaseLowPass, DesignIsThePrewarpedButterworth) {
  for (double fc : {2.0, 9.0, 16.0, 60.0}) {
    const ZeroPhaseLowPass q(fc, kT);
    EXPECT_NEAR(q.response(fc), 0.5, 1e-10) << fc;
    EXPECT_NEAR(q.response(0), 1.0, 1e-10) << fc;
    const double k = 2 * kPi * fc / std::tan(kPi * fc * kT);
    for (double f = 0.1; f < 450; f *= 1.3) {
      const double omega = k * std::tan(kPi * f * kT) / (2 * kPi * fc);
      EXPECT_NEAR(q.response(f), 1.0 / (1.0 + std::pow(omega, 4)), 1e-10) << fc << " " << f;
    }
  }
}

TEST(ZeroPhaseLowPass, FourthOrderIsThePrewarpedButterworth) {
  for (double fc : {2.0, 9.0, 16.0, 60.0}) {
    const ZeroPhaseLowPass q(fc, kT, 4);
    EXPECT_EQ(q.order(), 4);
    EXPECT_NEAR(q.response(fc), 0.5, 1e-10) << fc;
    EXPECT_NEAR(q.response(0), 1.0, 1e-10) << fc;
    const double k = 2 * kPi * fc / std::tan(kPi * fc * kT);
    for (double f = 0.1; f < 450; f *= 1.3) {
      const double omega = k * std::tan(kPi * f * kT) / (2 * kPi * fc);
      EXPECT_NEAR(q.response(f), 1.0 / (1.0 + std::pow(omega, 8)), 1e-10) << fc << " " << f;
    }
  }
  // What it is for: more of the band below f_c passes (what stays unlearned is 1 − Q).
  const ZeroPhaseLowPass q2(9.0, kT), q4(9.0, kT, 4);
  EXPECT_GT(q4.response(6.0), 0.95);
  EXPECT_LT(q2.response(6.0), 0.85);
  EXPECT_LT(q4.response(18.0), q2.response(18.0));
}

class ZeroPhaseSinusoids : public ::testing::TestWithParam<int> {};

TEST_P(ZeroPhaseSinusoids, ComeOutInPhaseScaledByQ1Squared) {
  const ZeroPhaseLowPass q(10.0, kT, GetParam());
  const Eigen::Index n = 20000;
  for (double f : {0.5, 3.0, 7.0, 10.0, 14.0, 25.0}) {
    Eigen::VectorXd x(n);
    for (Eigen::Index j = 0; j < n; ++j) x(j) = std::sin(2 * kPi * f * static_cast<double>(j) * kT);
    const Eigen::VectorXd y = q.apply(x);
    // Least squares y ≈ a sin + b cos over the middle half.
    double ss = 0, sc = 0, cc = 0, ys = 0, yc = 0;
    for (Eigen::Index j = n / 4; j < 3 * n / 4; ++j) {
      const double s = std::sin(2 * kPi * f * static_cast<double>(j) * kT);
      const double c = std::cos(2 * kPi * f * static_cast<double>(j) * kT);
      ss += s * s;
      sc += s * c;
      cc += c * c;
      ys += y(j) * s;
      yc += y(j) * c;
    }
    const double det = ss * cc - sc * sc;
    const double a = (ys * cc - yc * sc) / det;
    const double b = (yc * ss - ys * sc) / det;
    EXPECT_NEAR(a, std::norm(q.q1_response(f)), 1e-6) << f;
    EXPECT_NEAR(b, 0.0, 1e-6) << f << ": phase";
  }
}

INSTANTIATE_TEST_SUITE_P(Orders, ZeroPhaseSinusoids, ::testing::Values(2, 4));

TEST(ZeroPhaseLowPass, FourthOrderEdgePolicyIsBoundaryValuePadding) {
  // Oracle as below, with the two biquads in cascade each way.
  const ZeroPhaseLowPass q(12.0, kT, 4);
  std::vector<model::DiscreteTransferFunction> h;
  for (std::size_t i = 0; i < 2; ++i) {
    const Biquad& b = q.section(i);
    h.emplace_back(std::vector<double>{b.b0, b.b1, b.b2}, std::vector<double>{1.0, b.a1, b.a2}, kT);
  }
  const Eigen::Index n = 1500;
  Eigen::VectorXd x(n);
  for (Eigen::Index j = 0; j < n; ++j)
    x(j) = 0.3 + 0.7 * std::sin(2 * kPi * 4.0 * static_cast<double>(j) * kT + 0.4);
  const std::size_t pad = 30000;
  std::vector<double> w(pad, x(0));
  for (Eigen::Index j = 0; j < n; ++j) w.push_back(x(j));
  w.insert(w.end(), pad, x(n - 1));
  for (const auto& s : h) w = s.filter(w);
  std::reverse(w.begin(), w.end());
  for (const auto& s : h) w = s.filter(w);
  std::reverse(w.begin(), w.end());
  const Eigen::VectorXd y = q.apply(x);
  for (Eigen::Index j = 0; j < n; ++j)
    ASSERT_NEAR(y(j), w[pad + static_cast<std::size_t>(j)], 1e-10) << "sample " << j;
}

TEST(ZeroPhaseLowPass, UnityDcAndConstantEndsStayPut) {
  const ZeroPhaseLowPass q(9.0, kT);
  const Eigen::VectorXd c = Eigen::VectorXd::Constant(3000, -2.5);
  EXPECT_LT((q.apply(c) - c).cwiseAbs().maxCoeff(), 1e-12);
  // Rest-to-rest signal: at rest far from the motion, so its ends are returned unchanged.
  const model::JointTrajectory t =
      testing::out_and_back(testing::home(), model::JointVector::Constant(0.4), 0.5);
  const Eigen::VectorXd x = t.q().row(0).transpose();
  const Eigen::VectorXd y = q.apply(x);
  EXPECT_NEAR(y(0), x(0), 1e-7);  // 200 samples of rest: Q1 decays to ~1e-8
  EXPECT_NEAR(y(y.size() - 1), x(x.size() - 1), 1e-7);
  EXPECT_NEAR(y.sum() * kT, x.sum() * kT, 1e-6);  // unity DC: the area is kept
}

TEST(ZeroPhaseLowPass, EdgePolicyIsBoundaryValuePadding) {
  // Oracle: pad by 30 000 samples of the boundary values, run Q1 forward then backward from
  // rest with the model's DiscreteTransferFunction, cut the padding off.
  const ZeroPhaseLowPass q(12.0, kT);
  const model::DiscreteTransferFunction h({q.q1().b0, q.q1().b1, q.q1().b2},
                                          {1.0, q.q1().a1, q.q1().a2}, kT);
  auto g = std::mt19937_64(ilcan::test::seed());
  std::uniform_real_distribution<double> u(-1, 1);
  for (int c = 0; c < 5; ++c) {
    const Eigen::Index n = 1500;
    Eigen::VectorXd x(n);
    const double a = u(g), b = u(g), f = 1 + 10 * std::abs(u(g)), ph = u(g);
    for (Eigen::Index j = 0; j < n; ++j) {
      x(j) = a + b * std::sin(2 * kPi * f * static_cast<double>(j) * kT + ph);  // not at rest
    }
    const std::size_t pad = 30000;
    std::vector<double> w(pad, x(0));
    for (Eigen::Index j = 0; j < n; ++j) w.push_back(x(j));
    w.insert(w.end(), pad, x(n - 1));
    std::vector<double> fwd = h.filter(w);
    std::reverse(fwd.begin(), fwd.end());
    std::vector<double> bwd = h.filter(fwd);
    std::reverse(bwd.begin(), bwd.end());
    const Eigen::VectorXd y = q.apply(x);
    for (Eigen::Index j = 0; j < n; ++j) {
      ASSERT_NEAR(y(j), bwd[pad + static_cast<std::size_t>(j)], 1e-10) << "sample " << j;
    }
  }
}

TEST(ZeroPhaseLowPass, RejectsBadDesigns) {
  EXPECT_THROW(ZeroPhaseLowPass(0.0, kT), std::invalid_argument);
  EXPECT_THROW(ZeroPhaseLowPass(460.0, kT), std::invalid_argument);
  EXPECT_THROW(ZeroPhaseLowPass(10.0, 0.0), std::invalid_argument);
  EXPECT_THROW(ZeroPhaseLowPass(10.0, kT, 3), std::invalid_argument);
  EXPECT_THROW(ZeroPhaseLowPass(10.0, kT, 6), std::invalid_argument);
}

TEST(CentralDifferences, ExactOnQuadraticsInside) {
  Eigen::VectorXd x(50);
  for (Eigen::Index j = 0; j < 50; ++j) x(j) = 3.0 * std::pow(static_cast<double>(j) * kT, 2);
  const Eigen::VectorXd d = central_derivative(x, kT);
  const Eigen::VectorXd dd = central_second_derivative(x, kT);
  for (Eigen::Index j = 1; j < 49; ++j) {
    EXPECT_NEAR(d(j), 6.0 * static_cast<double>(j) * kT, 1e-9);
    EXPECT_NEAR(dd(j), 6.0, 1e-6);
  }
}

}  // namespace
}  // namespace ilcan::ilc
