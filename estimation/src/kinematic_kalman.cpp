// Kalman filter, RTS smoother and EM of eq. (42)–(43). See kinematic_kalman.hpp.
#include "ilcan/estimation/kinematic_kalman.hpp"

#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>

namespace ilcan::estimation {
namespace {

Matrix2d symmetrized(const Matrix2d& P) { return 0.5 * (P + P.transpose()); }

// Closed-form inverse of a symmetric positive definite 2×2 (the prediction covariance).
Matrix2d inverse_spd(const Matrix2d& P, std::size_t t) {
  const double det = P(0, 0) * P(1, 1) - P(0, 1) * P(1, 0);
  if (!(det > 0) || !std::isfinite(det)) {
    throw std::invalid_argument("kalman_smooth: prediction covariance P_{t+1|t} at sample " +
                                std::to_string(t + 1) +
                                " is not positive definite (det = " + std::to_string(det) +
                                "); expected Q and P_1 positive definite");
  }
  Matrix2d inv;
  inv << P(1, 1), -P(0, 1), -P(1, 0), P(0, 0);
  return inv / det;
}

// Symmetric, with eigenvalues at least `floor` (only touched when one is below it).
Matrix2d spd_floored(const Matrix2d& P, double floor) {
  Matrix2d S = symmetrized(P);
  // Eigenvalues of a symmetric 2×2 in closed form.
  const double m = 0.5 * (S(0, 0) + S(1, 1));
  const double d = 0.5 * (S(0, 0) - S(1, 1));
  const double r = std::hypot(d, S(0, 1));
  if (m - r >= floor) return S;
  Eigen::SelfAdjointEigenSolver<Matrix2d> es(S);
  const Vector2d ev = es.eigenvalues().cwiseMax(floor);
  return es.eigenvectors() * ev.asDiagonal() * es.eigenvectors().transpose();
}

void resize(SmootherOutput& o, std::size_t T) {
  o.x_smooth.resize(T);
  o.P_smooth.resize(T);
  o.P_lag.resize(T);
  o.x_filter.resize(T);
  o.P_filter.resize(T);
  o.x_pred.resize(T);
  o.P_pred.resize(T);
}

}  // namespace

KalmanModel kinematic_model(double period_s) {
  if (!(period_s > 0) || !std::isfinite(period_s)) {
    throw std::invalid_argument("kinematic_model: period " + std::to_string(period_s) +
                                " s; expected a finite period > 0");
  }
  KalmanModel m;
  m.A << 1.0, period_s, 0.0, 1.0;
  m.B << 0.5 * period_s * period_s, period_s;
  m.C << 1.0, 0.0;
  return m;
}

void kalman_smooth(const KalmanModel& model, const KalmanParams& params, const double* y,
                   const double* u, std::size_t T, SmootherOutput& out) {
  if (T < 2) {
    throw std::invalid_argument("kalman_smooth: " + std::to_string(T) +
                                " samples; expected at least 2");
  }
  resize(out, T);
  const Matrix2d& A = model.A;
  const Vector2d& B = model.B;
  const RowVector2d& C = model.C;
  const double R = params.R;
  constexpr double kLog2Pi = 1.8378770664093453;  // log(2π)

  // Forward filter.
  Vector2d x = params.x1;
  Matrix2d P = params.P1;
  double ll = 0;
  for (std::size_t t = 0; t < T; ++t) {
    out.x_pred[t] = x;
    out.P_pred[t] = P;
    const Vector2d PCt = P * C.transpose();
    const double S = C.dot(PCt) + R;
    if (!(S > 0) || !std::isfinite(S)) {
      throw std::invalid_argument("kalman_smooth: innovation variance " + std::to_string(S) +
                                  " at sample " + std::to_string(t) + "; expected > 0");
    }
    const double e = y[t] - C.dot(x);
    ll -= 0.5 * (kLog2Pi + std::log(S) + e * e / S);
    const Vector2d K = PCt / S;
    x += K * e;
    // Joseph-free symmetric update: P − K S Kᵀ keeps symmetry exactly.
    P -= (K * S) * K.transpose();
    out.x_filter[t] = x;
    out.P_filter[t] = P;
    x = A * x + B * u[t];
    P = A * P * A.transpose() + params.Q;
  }
  out.log_likelihood = ll;

  // RTS smoother with lag-one covariances.
  out.x_smooth[T - 1] = out.x_filter[T - 1];
  out.P_smooth[T - 1] = out.P_filter[T - 1];
  out.P_lag[0].setZero();
  for (std::size_t k = T - 1; k-- > 0;) {
    const Matrix2d J = out.P_filter[k] * A.transpose() * inverse_spd(out.P_pred[k + 1], k);
    out.x_smooth[k] = out.x_filter[k] + J * (out.x_smooth[k + 1] - out.x_pred[k + 1]);
    out.P_smooth[k] = symmetrized(out.P_filter[k] +
                                  J * (out.P_smooth[k + 1] - out.P_pred[k + 1]) * J.transpose());
    out.P_lag[k + 1] = out.P_smooth[k + 1] * J.transpose();
  }
}

KalmanParams em_m_step(const KalmanModel& model, const SmootherOutput& s, const double* y,
                       const double* u, std::size_t T, double min_variance) {
  const Matrix2d& A = model.A;
  const RowVector2d& C = model.C;
  KalmanParams p;
  p.x1 = s.x_smooth[0];
  p.P1 = spd_floored(s.P_smooth[0], min_variance);

  // Q: sums of E[(x_t − A x_{t−1} − B u_{t−1})(…)ᵀ], eq. (43).
  Matrix2d Q = Matrix2d::Zero();
  for (std::size_t t = 1; t < T; ++t) {
    const Vector2d r = s.x_smooth[t] - A * s.x_smooth[t - 1] - model.B * u[t - 1];
    const Matrix2d AL = A * s.P_lag[t].transpose();
    Q += r * r.transpose() + s.P_smooth[t] - AL - AL.transpose() +
         A * s.P_smooth[t - 1] * A.transpose();
  }
  p.Q = spd_floored(Q / static_cast<double>(T - 1), min_variance);

  double R = 0;
  for (std::size_t t = 0; t < T; ++t) {
    const double e = y[t] - C.dot(s.x_smooth[t]);
    R += e * e + C * s.P_smooth[t] * C.transpose();
  }
  p.R = std::max(R / static_cast<double>(T), min_variance);
  return p;
}

KalmanParams em_m_step(const KalmanModel& model, const SmootherOutput& s, const double* y,
                       const double* u, std::size_t T, const KalmanParams& current,
                       const EmOptions& options) {
  KalmanParams p = em_m_step(model, s, y, u, T, options.min_variance);
  if (options.q_form == EmOptions::QForm::kScaledShape) {
    const Matrix2d G = options.q_shape;
    const double sigma2 = 0.5 * (G.inverse() * p.Q).trace();
    p.Q = std::max(sigma2, options.min_variance) * G;
  }
  if (!options.estimate_Q) p.Q = current.Q;
  if (!options.estimate_R) p.R = current.R;
  if (!options.estimate_x1) {
    p.x1 = current.x1;
    p.P1 = current.P1;
  }
  return p;
}

EmFit fit_em(const KalmanModel& model, const KalmanParams& initial, const double* y,
             const double* u, std::size_t T, const EmOptions& options) {
  if (options.max_iterations < 0) {
    throw std::invalid_argument("fit_em: max_iterations " +
                                std::to_string(options.max_iterations) + "; expected >= 0");
  }
  EmFit fit;
  fit.params = initial;
  fit.log_likelihood.reserve(static_cast<std::size_t>(options.max_iterations) + 1);
  const double tolerance = options.tolerance_per_sample * static_cast<double>(T);
  kalman_smooth(model, fit.params, y, u, T, fit.smoother);
  fit.log_likelihood.push_back(fit.smoother.log_likelihood);
  while (fit.iterations < options.max_iterations) {
    const KalmanParams next = em_m_step(model, fit.smoother, y, u, T, fit.params, options);
    fit.params = next;
    kalman_smooth(model, fit.params, y, u, T, fit.smoother);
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
