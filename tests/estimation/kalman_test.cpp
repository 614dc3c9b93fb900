// Kalman filter + RTS smoother of eq. (42) against the batch (information-form) least-squares
// solution of the same linear-Gaussian problem: the smoothed means are the minimizer, the
// smoothed and lag-one covariances are blocks of the inverse Hessian, and the log-likelihood is
// the Gaussian density of the stacked outputs. Seeded random models, --count cases.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>
#include <stdexcept>
#include <vector>

#include "ilcan/estimation/kinematic_kalman.hpp"
#include "test_options.hpp"

namespace ilcan::estimation {
namespace {

std::mt19937_64 rng(std::uint64_t salt) {
  return std::mt19937_64(ilcan::test::seed() * 0x9E3779B97F4A7C15ULL + salt);
}

Matrix2d random_spd(std::mt19937_64& g, double scale) {
  std::normal_distribution<double> n(0, 1);
  Matrix2d L;
  L << n(g), 0, n(g), n(g);
  return scale * (L * L.transpose() + 0.1 * Matrix2d::Identity());
}

struct Problem {
  KalmanModel model;
  KalmanParams params;
  std::vector<double> y;
  std::vector<double> u;
};

Problem random_problem(std::mt19937_64& g, std::size_t T) {
  std::normal_distribution<double> n(0, 1);
  Problem p;
  // Near-stable A keeps the dense oracle (T × T output covariance) well conditioned.
  p.model.A << 0.9 + 0.1 * n(g), 0.3 * n(g), 0.2 * n(g), 0.8 + 0.1 * n(g);
  p.model.B << n(g), n(g);
  p.model.C << 1 + 0.3 * n(g), 0.5 * n(g);
  p.params.x1 << n(g), n(g);
  p.params.P1 = random_spd(g, 1.0);
  p.params.Q = random_spd(g, 0.1);
  p.params.R = 0.05 + std::abs(n(g));
  p.y.resize(T);
  p.u.resize(T);
  for (std::size_t t = 0; t < T; ++t) {
    p.y[t] = 3 * n(g);
    p.u[t] = n(g);
  }
  return p;
}

// Information form of the smoothing problem over X = [x_0; …; x_{T−1}]:
// minimize ‖x_0 − x̂_1‖²_{P1⁻¹} + Σ ‖x_{t+1} − A x_t − B u_t‖²_{Q⁻¹} + Σ (y_t − C x_t)²/R.
struct Batch {
  Eigen::VectorXd mean;
  Eigen::MatrixXd cov;
};

Batch batch_solution(const Problem& p) {
  const auto T = static_cast<Eigen::Index>(p.y.size());
  const Eigen::Index n = 2 * T;
  Eigen::MatrixXd H = Eigen::MatrixXd::Zero(n, n);
  Eigen::VectorXd g = Eigen::VectorXd::Zero(n);
  const Matrix2d P1i = p.params.P1.inverse();
  const Matrix2d Qi = p.params.Q.inverse();
  const Matrix2d& A = p.model.A;
  H.block<2, 2>(0, 0) += P1i;
  g.segment<2>(0) += P1i * p.params.x1;
  for (Eigen::Index t = 0; t + 1 < T; ++t) {
    // residual x_{t+1} − A x_t − B u_t = [−A  I] [x_t; x_{t+1}] − B u_t
    Eigen::Matrix<double, 2, 4> G;
    G << -A, Matrix2d::Identity();
    H.block<4, 4>(2 * t, 2 * t) += G.transpose() * Qi * G;
    g.segment<4>(2 * t) += G.transpose() * Qi * p.model.B * p.u[static_cast<std::size_t>(t)];
  }
  for (Eigen::Index t = 0; t < T; ++t) {
    H.block<2, 2>(2 * t, 2 * t) += p.model.C.transpose() * p.model.C / p.params.R;
    g.segment<2>(2 * t) += p.model.C.transpose() * p.y[static_cast<std::size_t>(t)] / p.params.R;
  }
  Batch b;
  b.cov = H.inverse();
  b.mean = b.cov * g;
  return b;
}

// log N(y; μ, Σ) of the stacked outputs, by propagating the prior moments.
double batch_log_likelihood(const Problem& p) {
  const auto T = static_cast<Eigen::Index>(p.y.size());
  // x_t = Φ_t x_0 + Σ_{s<t} Φ_{t,s+1}(B u_s + w_s): build mean and covariance of X.
  Eigen::VectorXd mx(2 * T);
  Eigen::MatrixXd Px = Eigen::MatrixXd::Zero(2 * T, 2 * T);
  // Build X = M z + c, z = [x_0 − x̂_1; w_0; …; w_{T−2}] ~ N(0, blkdiag(P1, Q, …)).
  Eigen::MatrixXd M = Eigen::MatrixXd::Zero(2 * T, 2 * T);
  Eigen::MatrixXd S = Eigen::MatrixXd::Zero(2 * T, 2 * T);
  S.block<2, 2>(0, 0) = p.params.P1;
  for (Eigen::Index t = 1; t < T; ++t) S.block<2, 2>(2 * t, 2 * t) = p.params.Q;
  mx.segment<2>(0) = p.params.x1;
  M.block<2, 2>(0, 0).setIdentity();
  for (Eigen::Index t = 1; t < T; ++t) {
    mx.segment<2>(2 * t) =
        p.model.A * mx.segment<2>(2 * (t - 1)) + p.model.B * p.u[static_cast<std::size_t>(t - 1)];
    M.middleRows<2>(2 * t) = p.model.A * M.middleRows<2>(2 * (t - 1));
    M.block<2, 2>(2 * t, 2 * t) += Matrix2d::Identity();
  }
  Px = M * S * M.transpose();
  Eigen::MatrixXd Cb = Eigen::MatrixXd::Zero(T, 2 * T);
  for (Eigen::Index t = 0; t < T; ++t) Cb.block<1, 2>(t, 2 * t) = p.model.C;
  const Eigen::MatrixXd Sy =
      Cb * Px * Cb.transpose() + p.params.R * Eigen::MatrixXd::Identity(T, T);
  Eigen::VectorXd e(T);
  for (Eigen::Index t = 0; t < T; ++t) e(t) = p.y[static_cast<std::size_t>(t)];
  e -= Cb * mx;
  const Eigen::LLT<Eigen::MatrixXd> llt(Sy);
  const double logdet = 2 * llt.matrixL().toDenseMatrix().diagonal().array().log().sum();
  return -0.5 * (static_cast<double>(T) * std::log(2 * std::numbers::pi) + logdet +
                 e.dot(llt.solve(e)));
}

TEST(KalmanSmoother, EqualsBatchLeastSquaresOnRandomModels) {
  auto g = rng(1);
  std::uniform_int_distribution<std::size_t> len(2, 30);
  const std::uint64_t cases = std::max<std::uint64_t>(1, ilcan::test::count());
  double worst_mean = 0;
  double worst_cov = 0;
  double worst_ll = 0;
  SmootherOutput out;
  for (std::uint64_t c = 0; c < cases; ++c) {
    const std::size_t T = len(g);
    const Problem p = random_problem(g, T);
    kalman_smooth(p.model, p.params, p.y.data(), p.u.data(), T, out);
    const Batch b = batch_solution(p);
    const double scale_m = 1 + b.mean.cwiseAbs().maxCoeff();
    const double scale_c = 1 + b.cov.cwiseAbs().maxCoeff();
    for (std::size_t t = 0; t < T; ++t) {
      const auto i = static_cast<Eigen::Index>(2 * t);
      worst_mean =
          std::max(worst_mean, (out.x_smooth[t] - b.mean.segment<2>(i)).cwiseAbs().maxCoeff() /
                                   scale_m);
      worst_cov = std::max(
          worst_cov, (out.P_smooth[t] - b.cov.block<2, 2>(i, i)).cwiseAbs().maxCoeff() / scale_c);
      if (t > 0) {
        // P_{t,t−1|T} = Cov(x_t, x_{t−1}): the block (t, t−1) of the inverse Hessian.
        worst_cov = std::max(
            worst_cov,
            (out.P_lag[t] - b.cov.block<2, 2>(i, i - 2)).cwiseAbs().maxCoeff() / scale_c);
      }
    }
    const double ll = batch_log_likelihood(p);
    worst_ll = std::max(worst_ll, std::abs(out.log_likelihood - ll) / (1 + std::abs(ll)));
  }
  EXPECT_LT(worst_mean, 1e-8);
  EXPECT_LT(worst_cov, 1e-8);
  EXPECT_LT(worst_ll, 1e-6);  // the dense T×T oracle's own rounding dominates
}

TEST(KalmanSmoother, KinematicModelOfEq42) {
  const KalmanModel m = kinematic_model(0.001);
  EXPECT_DOUBLE_EQ(m.A(0, 1), 0.001);
  EXPECT_DOUBLE_EQ(m.A(1, 0), 0.0);
  EXPECT_DOUBLE_EQ(m.B(0), 0.5e-6);
  EXPECT_DOUBLE_EQ(m.B(1), 0.001);
  EXPECT_DOUBLE_EQ(m.C(0), 1.0);
  EXPECT_DOUBLE_EQ(m.C(1), 0.0);
  EXPECT_THROW((void)kinematic_model(0.0), std::invalid_argument);
  EXPECT_THROW((void)kinematic_model(std::nan("")), std::invalid_argument);
}

TEST(KalmanSmoother, RejectsTooShortAndNonPositiveVariance) {
  const KalmanModel m = kinematic_model(0.01);
  KalmanParams p;
  SmootherOutput out;
  const std::vector<double> y{1.0, 2.0, 3.0};
  EXPECT_THROW(kalman_smooth(m, p, y.data(), y.data(), 1, out), std::invalid_argument);
  p.R = 0;
  p.P1.setZero();
  try {
    kalman_smooth(m, p, y.data(), y.data(), 3, out);
    FAIL() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("sample 0"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace ilcan::estimation
