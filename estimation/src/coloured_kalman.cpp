// Three-state KKF with a coloured rough-estimate error, its smoother and EM. See
// coloured_kalman.hpp.
#include "ilcan/estimation/coloured_kalman.hpp"

#include <Eigen/Cholesky>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace ilcan::estimation {
namespace {

Matrix3d sym(const Matrix3d& P) { return 0.5 * (P + P.transpose()); }

Matrix3d process_noise(const ColouredModel& m, const ColouredParams& p) {
  Matrix3d Q = Matrix3d::Zero();
  Q.topLeftCorner<2, 2>() = p.sigma_a2 * m.G;
  Q(2, 2) = p.sigma_e2;
  return Q;
}

}  // namespace

ColouredModel coloured_model(double period_s, double error_time_s) {
  if (!(period_s > 0) || !std::isfinite(period_s))
    throw std::invalid_argument("coloured_model: period " + std::to_string(period_s) +
                                " s; expected a finite period > 0");
  if (!(error_time_s > 0) || !std::isfinite(error_time_s))
    throw std::invalid_argument("coloured_model: error correlation time " +
                                std::to_string(error_time_s) + " s; expected finite > 0");
  ColouredModel m;
  m.A << 1.0, period_s, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, std::exp(-period_s / error_time_s);
  m.B << 0.5 * period_s * period_s, period_s, 0.0;
  const Eigen::Vector2d b = m.B.head<2>();
  m.G = b * b.transpose();
  m.G.diagonal() += 1e-3 * b.cwiseProduct(b);
  return m;
}

void coloured_smooth(const ColouredModel& m, const ColouredParams& p, const double* y,
                     const double* u, std::size_t T, ColouredSmoother& out) {
  if (T < 2)
    throw std::invalid_argument("coloured_smooth: " + std::to_string(T) +
                                " samples; expected at least 2");
  for (auto* v : {&out.x_smooth, &out.x_filter, &out.x_pred}) v->resize(T);
  for (auto* v : {&out.P_smooth, &out.P_filter, &out.P_pred, &out.P_lag}) v->resize(T);
  const Matrix3d Q = process_noise(m, p);
  const Matrix3d& A = m.A;
  const Eigen::RowVector3d& C = m.C;
  constexpr double kLog2Pi = 1.8378770664093453;
  Vector3d x = p.x1;
  Matrix3d P = p.P1;
  double ll = 0;
  for (std::size_t t = 0; t < T; ++t) {
    out.x_pred[t] = x;
    out.P_pred[t] = P;
    const Vector3d PC = P * C.transpose();
    const double S = C.dot(PC) + p.R;
    if (!(S > 0) || !std::isfinite(S))
      throw std::invalid_argument("coloured_smooth: innovation variance " + std::to_string(S) +
                                  " at sample " + std::to_string(t) + "; expected > 0");
    const double e = y[t] - C.dot(x);
    ll -= 0.5 * (kLog2Pi + std::log(S) + e * e / S);
    const Vector3d K = PC / S;
    x += K * e;
    P = sym(P - (K * S) * K.transpose());
    out.x_filter[t] = x;
    out.P_filter[t] = P;
    x = A * x + m.B * u[t];
    P = sym(A * P * A.transpose() + Q);
  }
  out.log_likelihood = ll;
  out.x_smooth[T - 1] = out.x_filter[T - 1];
  out.P_smooth[T - 1] = out.P_filter[T - 1];
  out.P_lag[0].setZero();
  for (std::size_t k = T - 1; k-- > 0;) {
    const Eigen::LDLT<Matrix3d> ldlt(out.P_pred[k + 1]);
    if (ldlt.info() != Eigen::Success || !(ldlt.vectorD().minCoeff() > 0))
      throw std::invalid_argument("coloured_smooth: prediction covariance at sample " +
                                  std::to_string(k + 1) + " is not positive definite");
    // J = P_{k|k} Aᵀ P_{k+1|k}⁻¹ = (P_{k+1|k}⁻¹ A P_{k|k})ᵀ
    const Matrix3d J = ldlt.solve(A * out.P_filter[k]).transpose();
    out.x_smooth[k] = out.x_filter[k] + J * (out.x_smooth[k + 1] - out.x_pred[k + 1]);
    out.P_smooth[k] =
        sym(out.P_filter[k] + J * (out.P_smooth[k + 1] - out.P_pred[k + 1]) * J.transpose());
    out.P_lag[k + 1] = out.P_smooth[k + 1] * J.transpose();
  }
}

ColouredFit fit_coloured_em(const ColouredModel& m, const ColouredParams& initial,
                            const double* y, const double* u, std::size_t T,
                            const ColouredEmOptions& options) {
  if (options.max_iterations < 0)
    throw std::invalid_argument("fit_coloured_em: max_iterations " +
                                std::to_string(options.max_iterations) + "; expected >= 0");
  ColouredFit fit;
  fit.params = initial;
  const double tolerance = options.tolerance_per_sample * static_cast<double>(T);
  coloured_smooth(m, fit.params, y, u, T, fit.smoother);
  fit.log_likelihood.push_back(fit.smoother.log_likelihood);
  const Eigen::Matrix2d Ginv = m.G.inverse();
  const Matrix3d& A = m.A;
  while (fit.iterations < options.max_iterations) {
    const ColouredSmoother& s = fit.smoother;
    Matrix3d Qh = Matrix3d::Zero();
    for (std::size_t t = 1; t < T; ++t) {
      const Vector3d r = s.x_smooth[t] - A * s.x_smooth[t - 1] - m.B * u[t - 1];
      const Matrix3d AL = A * s.P_lag[t].transpose();
      Qh += r * r.transpose() + s.P_smooth[t] - AL - AL.transpose() +
            A * s.P_smooth[t - 1] * A.transpose();
    }
    Qh /= static_cast<double>(T - 1);
    double R = 0;
    for (std::size_t t = 0; t < T; ++t) {
      const double e = y[t] - m.C.dot(s.x_smooth[t]);
      R += e * e + m.C.dot(s.P_smooth[t] * m.C.transpose());
    }
    ColouredParams next;
    next.sigma_a2 =
        std::max(0.5 * (Ginv * Eigen::Matrix2d(Qh.topLeftCorner<2, 2>())).trace(),
                 options.min_variance);
    next.sigma_e2 = std::max(Qh(2, 2), options.min_variance);
    next.R = std::max(R / static_cast<double>(T), options.min_variance);
    next.x1 = s.x_smooth[0];
    next.P1 = sym(s.P_smooth[0]);
    next.P1.diagonal() = next.P1.diagonal().cwiseMax(options.min_variance);
    fit.params = next;
    coloured_smooth(m, fit.params, y, u, T, fit.smoother);
    ++fit.iterations;
    const double gain = fit.smoother.log_likelihood - fit.log_likelihood.back();
    fit.log_likelihood.push_back(fit.smoother.log_likelihood);
    if (gain < tolerance) {
      fit.converged = true;
      break;
    }
  }
  return fit;
}

}  // namespace ilcan::estimation
