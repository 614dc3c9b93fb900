// Decoupled kinematic Kalman filter of one joint, eq. (42), its Rauch–Tung–Striebel smoother
// with lag-one covariances, and expectation maximization of x̂_1, P_1, Q, R, eq. (43).
//
// Model (eq. 42, one joint, Δt the sample period):
//   x(j+1) = A x(j) + B u(j) + w(j),  x = [q_l; q̇_l],  A = [1 Δt; 0 1],  B = [Δt²/2; Δt],
//   y(j)   = C x(j) + v(j),           C = [1 0],
// with u(j) = q̂̈_l(j) of eq. (39) [rad/s²] and y(j) = q̂_l^o(j) of eq. (35) [rad];
// x(1) ~ N(x̂_1, P_1), w ~ N(0, Q) (2×2), v ~ N(0, R) (scalar). The code takes any (A, B, C)
// of this shape so the smoother can be checked against batch least squares on generic models.
//
// Conventions (Shumway & Stoffer): x̂_{t|t-1}, P_{t|t-1} predicted; x̂_{t|t}, P_{t|t} filtered;
// x̂_{t|T}, P_{t|T} smoothed; P_{t,t-1|T} = Cov(x_t, x_{t-1} | y_1..T). Smoother gain
// J_t = P_{t|t} Aᵀ P_{t+1|t}⁻¹, P_{t+1,t|T} = P_{t+1|T} J_tᵀ.
// The log-likelihood is the innovations form Σ_t −½ [log(2π S_t) + e_t²/S_t].
//
// Everything inside is fixed-size 2×2; a workspace holds the per-sample arrays so repeated
// smoothing (EM) does not allocate.
#pragma once

#include <cstddef>
#include <vector>

#include <Eigen/Core>

namespace ilcan::estimation {

using Eigen::Matrix2d;
using Eigen::RowVector2d;
using Eigen::Vector2d;

//! A two-state, scalar-input, scalar-output linear-Gaussian model's known matrices.
struct KalmanModel {
  Matrix2d A{Matrix2d::Identity()};  //!< state transition [1, s; 0, 1] in eq. (42)
  Vector2d B{Vector2d::Zero()};      //!< input matrix [s²; s] in eq. (42)
  RowVector2d C{1.0, 0.0};           //!< output matrix [-] in eq. (42)
};

//! The kinematic model of eq. (42) at period Δt = period_s [s].
[[nodiscard]] KalmanModel kinematic_model(double period_s);

//! The unknowns EM estimates (eq. 43). Units for eq. (42): x̂_1 [rad; rad/s], P_1 and Q in
//! [rad², rad²/s; rad²/s, rad²/s²], R [rad²].
struct KalmanParams {
  Vector2d x1{Vector2d::Zero()};      //!< mean of the initial state x(1)
  Matrix2d P1{Matrix2d::Identity()};  //!< covariance of the initial state x(1)
  Matrix2d Q{Matrix2d::Identity()};   //!< process-noise covariance of w
  double R = 1.0;                     //!< measurement-noise variance of v
};

//! Smoothed moments of one run, one entry per sample t = 0 … T−1 (0-based: t = 0 is the
//! paper's j = 1). `P_lag[t]` is P_{t,t-1|T} for t ≥ 1 (entry 0 unused, zero).
struct SmootherOutput {
  std::vector<Vector2d> x_smooth;  //!< x̂_{t|T}
  std::vector<Matrix2d> P_smooth;  //!< P_{t|T}
  std::vector<Matrix2d> P_lag;     //!< P_{t,t-1|T}
  std::vector<Vector2d> x_filter;  //!< x̂_{t|t}
  std::vector<Matrix2d> P_filter;  //!< P_{t|t}
  std::vector<Vector2d> x_pred;    //!< x̂_{t|t-1} (t = 0: x̂_1)
  std::vector<Matrix2d> P_pred;    //!< P_{t|t-1} (t = 0: P_1)
  double log_likelihood = 0;       //!< log p(y_1..T) under the parameters used [-]
};

//! Forward Kalman filter + RTS smoother with lag-one covariances. `y` and `u` have the same
//! length T ≥ 2 (u[T−1] is not used). Reuses `out`'s storage.
//! @throws std::invalid_argument when the lengths differ or T < 2, or an innovation variance
//!         is not positive (R ≤ 0 with a singular prediction), naming the sample.
void kalman_smooth(const KalmanModel& model, const KalmanParams& params, const double* y,
                   const double* u, std::size_t T, SmootherOutput& out);

//! One M-step of eq. (43) from a smoother output: new x̂_1, P_1, Q (1/(T−1) Σ over t ≥ 1) and
//! R (1/T Σ), covariances symmetrized and kept positive definite (eigenvalues floored at
//! `min_variance` only if they fall below it).
[[nodiscard]] KalmanParams em_m_step(const KalmanModel& model, const SmootherOutput& s,
                                     const double* y, const double* u, std::size_t T,
                                     double min_variance);

struct EmOptions;
//! The M-step as `options` restricts it (EmOptions::q_form, estimate_Q/R/x1), from `current`.
[[nodiscard]] KalmanParams em_m_step(const KalmanModel& model, const SmootherOutput& s,
                                     const double* y, const double* u, std::size_t T,
                                     const KalmanParams& current, const EmOptions& options);

//! Stopping rule and start of EM.
struct EmOptions {
  int max_iterations = 500;  //!< M-steps at most [-] (EM normally stops on the tolerance)
  //! Stop when the log-likelihood gain of an iteration falls below this many nats per sample
  //! (a gain below it changes no estimate visibly) [-].
  double tolerance_per_sample = 1e-6;
  //! Floor for the eigenvalues of P_1, Q and for R, only applied when an M-step would go below
  //! it (numerical safety; in [rad²]-like units of the entries) [-].
  double min_variance = 1e-30;
  //! Form of Q the M-step fits. kFull: any 2×2 (eq. 43 as printed); kScaledShape: σ² G with
  //! G = q_shape fixed and only σ² fitted, σ² = tr(G⁻¹ Q̂)/2 with Q̂ eq. (43)'s full update (the
  //! maximum of the expected likelihood over σ²) — an acceleration-noise model of the input.
  enum class QForm { kFull, kScaledShape } q_form = QForm::kFull;
  Matrix2d q_shape{Matrix2d::Identity()};  //!< G of kScaledShape (positive definite)
  bool estimate_Q = true;   //!< false: Q stays at its start value
  bool estimate_R = true;   //!< false: R stays at its start value
  bool estimate_x1 = true;  //!< false: x̂_1, P_1 stay at their start values
};

//! Result of EM on one joint.
struct EmFit {
  KalmanParams params;                  //!< the parameters of the last E-step
  std::vector<double> log_likelihood;   //!< log-likelihood of every E-step, in order [-]
  int iterations = 0;                   //!< M-steps done [-]
  bool converged = false;               //!< stopped by the tolerance (not the iteration cap)
  SmootherOutput smoother;              //!< smoother output under `params`
};

//! EM (E-step: kalman_smooth; M-step: em_m_step) from `initial` until the log-likelihood gain
//! is below options.tolerance_per_sample · T or options.max_iterations M-steps were done.
//! The returned smoother output and log_likelihood.back() belong to `params`.
//! @throws std::invalid_argument as kalman_smooth, or when max_iterations < 0.
[[nodiscard]] EmFit fit_em(const KalmanModel& model, const KalmanParams& initial, const double* y,
                           const double* u, std::size_t T, const EmOptions& options = {});

}  // namespace ilcan::estimation
