// EM of eq. (43) on the kinematic model of eq. (42): it recovers known Q and R from long
// synthetic data, its log-likelihood never decreases, and its covariances stay symmetric
// positive definite.
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "ilcan/estimation/kinematic_kalman.hpp"
#include "test_options.hpp"

namespace ilcan::estimation {
namespace {

std::mt19937_64 rng(std::uint64_t salt) {
  return std::mt19937_64(ilcan::test::seed() * 0x9E3779B97F4A7C15ULL + salt);
}

struct Data {
  std::vector<double> y;
  std::vector<double> u;
};

// Draws x(1) ~ N(x1, P1), then eq. (42) with w ~ N(0, Q), v ~ N(0, R) and a smooth input.
Data simulate(const KalmanModel& m, const KalmanParams& truth, std::size_t T,
              std::mt19937_64& g) {
  std::normal_distribution<double> n(0, 1);
  const Matrix2d Lq = truth.Q.llt().matrixL();
  const Matrix2d L1 = truth.P1.llt().matrixL();
  Data d;
  d.y.resize(T);
  d.u.resize(T);
  Vector2d x = truth.x1 + L1 * Vector2d(n(g), n(g));
  for (std::size_t t = 0; t < T; ++t) {
    d.u[t] = 2.0 * std::sin(0.003 * static_cast<double>(t));
    d.y[t] = m.C.dot(x) + std::sqrt(truth.R) * n(g);
    x = m.A * x + m.B * d.u[t] + Lq * Vector2d(n(g), n(g));
  }
  return d;
}

bool is_spd(const Matrix2d& P) {
  return P == P.transpose() && Eigen::SelfAdjointEigenSolver<Matrix2d>(P).eigenvalues()(0) > 0;
}

// Truth of the recovery test, with Δt = 10 ms: √R = 10 mrad, position increments
// √Q00 = 1 mrad, velocity increments √Q11 = 20 mrad/s, uncorrelated. Every noise source is
// visible in the data at these scales (none is drowned by another over the run).
KalmanParams recovery_truth() {
  KalmanParams p;
  p.x1 << 0.1, -0.2;
  p.P1 << 1e-4, 0, 0, 1e-2;
  const double s0 = 1e-3;
  const double s1 = 2e-2;
  p.Q << s0 * s0, 0, 0, s1 * s1;
  p.R = 1e-4;
  return p;
}

KalmanParams poor_start(const KalmanParams& truth) {
  KalmanParams p = truth;
  p.x1.setZero();
  p.P1 = Matrix2d::Identity();
  p.Q = 30.0 * truth.Q.diagonal().asDiagonal();
  p.R = truth.R / 20.0;
  return p;
}

// Statistical tolerance. With T = 50 000 samples a complete-data variance estimate has a
// relative standard error √(2/T) ≈ 0.63 %; with the states latent the information is lower
// (allow a factor 4 in standard error: 2.5 %); the tolerances are ≈ 3–4 such standard errors
// (8 % for R and Q11, 12 % for Q00, the entry least visible next to R). The off-diagonal Q01
// is only weakly identified at this length and is covered by the likelihood-ratio check
// instead: 2 (ℓ(θ̂) − ℓ(θ_true)) is asymptotically χ² with at most 9 degrees of freedom
// (Q: 3, R: 1, x̂_1: 2, P_1: 3); a value above 30 has probability < 5e-4.
TEST(Em, RecoversKnownQAndRFromLongData) {
  const KalmanModel m = kinematic_model(0.01);
  const KalmanParams truth = recovery_truth();
  auto g = rng(21);
  const std::size_t T = 50000;
  const Data d = simulate(m, truth, T, g);
  EmOptions opt;
  opt.max_iterations = 3000;
  opt.tolerance_per_sample = 1e-9;
  KalmanParams start = truth;  // a factor 3 off in every variance, no initial state
  start.x1.setZero();
  start.P1 = Matrix2d::Identity();
  start.Q = 3.0 * truth.Q;
  start.R = truth.R / 3.0;
  const EmFit fit = fit_em(m, start, d.y.data(), d.u.data(), T, opt);
  const KalmanParams& e = fit.params;
  EXPECT_TRUE(fit.converged) << fit.iterations << " iterations";
  EXPECT_NEAR(e.R / truth.R, 1.0, 0.08);
  EXPECT_NEAR(e.Q(0, 0) / truth.Q(0, 0), 1.0, 0.12);
  EXPECT_NEAR(e.Q(1, 1) / truth.Q(1, 1), 1.0, 0.08);
  SmootherOutput at_truth;
  kalman_smooth(m, truth, d.y.data(), d.u.data(), T, at_truth);
  const double lr = 2 * (fit.log_likelihood.back() - at_truth.log_likelihood);
  EXPECT_GT(lr, -1e-6) << "EM ended below the likelihood of the true parameters";
  EXPECT_LT(lr, 30.0);
  std::printf("EM: %d iterations; R %.4g (true %.4g), Q00 %.4g (%.4g), Q11 %.4g (%.4g), "
              "Q01 %.4g (%.4g); LR %.3g\n",
              fit.iterations, e.R, truth.R, e.Q(0, 0), truth.Q(0, 0), e.Q(1, 1), truth.Q(1, 1),
              e.Q(0, 1), truth.Q(0, 1), lr);
}

TEST(Em, LogLikelihoodNeverDecreasesAndCovariancesStaySpd) {
  auto g = rng(22);
  std::uniform_real_distribution<double> lg(-4, 0);
  const std::uint64_t cases = std::clamp<std::uint64_t>(ilcan::test::count() / 50, 4, 200);
  double worst_drop = 0;
  for (std::uint64_t c = 0; c < cases; ++c) {
    const double dt = std::pow(10.0, lg(g) * 0.5 - 1);  // 1 ms … 100 ms
    const KalmanModel m = kinematic_model(dt);
    KalmanParams truth;
    const double s0 = std::pow(10.0, lg(g) - 1);
    const double s1 = std::pow(10.0, lg(g));
    truth.Q << s0 * s0, 0, 0, s1 * s1;
    truth.R = std::pow(10.0, 2 * (lg(g) - 1));
    truth.P1 = Matrix2d::Identity();
    const Data d = simulate(m, truth, 500 + c * 37 % 2000, g);
    EmOptions opt;
    opt.max_iterations = 60;
    opt.tolerance_per_sample = -std::numeric_limits<double>::infinity();  // run them all
    const EmFit fit = fit_em(m, poor_start(truth), d.y.data(), d.u.data(), d.y.size(), opt);
    ASSERT_EQ(fit.log_likelihood.size(), 61u);
    for (std::size_t k = 1; k < fit.log_likelihood.size(); ++k) {
      const double drop = fit.log_likelihood[k - 1] - fit.log_likelihood[k];
      worst_drop = std::max(worst_drop, drop / (1 + std::abs(fit.log_likelihood[k])));
    }
    EXPECT_TRUE(is_spd(fit.params.Q)) << fit.params.Q;
    EXPECT_TRUE(is_spd(fit.params.P1)) << fit.params.P1;
    EXPECT_GT(fit.params.R, 0);
  }
  EXPECT_LT(worst_drop, 1e-12);
}

TEST(Em, StopsAtTheToleranceAndRecordsEveryEStep) {
  const KalmanModel m = kinematic_model(0.01);
  const KalmanParams truth = recovery_truth();
  auto g = rng(23);
  const Data d = simulate(m, truth, 5000, g);
  EmOptions opt;
  opt.max_iterations = 500;
  opt.tolerance_per_sample = 1e-4;
  const EmFit fit = fit_em(m, poor_start(truth), d.y.data(), d.u.data(), 5000, opt);
  EXPECT_TRUE(fit.converged);
  ASSERT_EQ(fit.log_likelihood.size(), static_cast<std::size_t>(fit.iterations) + 1);
  const std::size_t k = fit.log_likelihood.size();
  EXPECT_LT(fit.log_likelihood[k - 1] - fit.log_likelihood[k - 2], 1e-4 * 5000);
  EXPECT_EQ(fit.log_likelihood.back(), fit.smoother.log_likelihood);
  opt.max_iterations = 0;
  const EmFit none = fit_em(m, truth, d.y.data(), d.u.data(), 5000, opt);
  EXPECT_EQ(none.iterations, 0);
  EXPECT_EQ(none.log_likelihood.size(), 1u);
  opt.max_iterations = -1;
  EXPECT_THROW((void)fit_em(m, truth, d.y.data(), d.u.data(), 5000, opt), std::invalid_argument);
}

}  // namespace
}  // namespace ilcan::estimation
