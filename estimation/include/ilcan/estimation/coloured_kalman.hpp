// The kinematic Kalman filter of eq. (42) with the rough estimate's error as a coloured
// (first-order Gauss–Markov) state, its RTS smoother and EM (issue 19). DEVIATION from eq.
// (42b), EstimatorOptions::kkf_model = KkfModel::kColouredError; the paper's white-noise form
// stays KkfModel::kWhite (kinematic_kalman.hpp).
//
// Why: eq. (42b) models y = q̂_l^o − q_l as white noise v, but the rough estimate's error is
// the deflection error of eq. (35) (stiffness, motor inertia and friction mismatch times smooth
// torques): smooth, slow, millirad. Under the white model y is a measurement that is almost
// noise-free at high frequency, so EM run to convergence drives R → 0 and Q up until the
// smoother returns y (seed 1: 0.576 mm TCP after 500 iterations, 0.256 mm at the old 60
// iteration cap, 0.249 mm with EM off). Here
//   x = [q_l; q̇_l; e],  x(j+1) = A x(j) + B u(j) + w(j),  y(j) = q_l(j) + e(j) + v(j),
//   A = [1 Δt 0; 0 1 0; 0 0 φ],  B = [Δt²/2; Δt; 0],  C = [1 0 1],
//   w ~ N(0, diag(σ_a² G, σ_e²)),  G = B Bᵀ + 10⁻³ diag(B)² (input-acceleration noise),
//   e: stationary variance σ_e²/(1 − φ²), correlation time τ_e = −Δt/ln φ,
// so the smoother splits y − ∬u into the doubly integrated input noise (falls like 1/ω⁴) and
// the coloured error (1/ω² above 1/τ_e) by their spectra. EM fits σ_a², σ_e², R (and x̂_1, P_1)
// and keeps φ: the M-step updates stay in this structured family, each the maximum of the
// expected complete-data log-likelihood over its parameter, so the likelihood rises
// monotonically and converges — and more iterations do not change the estimate visibly
// (tests/estimation/coloured_kalman_test.cpp: caps 60 and 500 agree within 2 %).
#pragma once

#include <cstddef>
#include <vector>

#include <Eigen/Core>

namespace ilcan::estimation {

using Matrix3d = Eigen::Matrix3d;
using Vector3d = Eigen::Vector3d;

//! The augmented model's known part.
struct ColouredModel {
  Matrix3d A{Matrix3d::Identity()};          //!< [1 Δt 0; 0 1 0; 0 0 φ]
  Vector3d B{Vector3d::Zero()};              //!< [Δt²/2; Δt; 0]
  Eigen::RowVector3d C{1.0, 0.0, 1.0};       //!< y = q_l + e
  Eigen::Matrix2d G{Eigen::Matrix2d::Identity()};  //!< shape of the [q, q̇] block of Q
};

//! The model at period Δt [s] with the error's correlation time τ_e [s].
//! @throws std::invalid_argument when Δt or τ_e is not finite > 0.
[[nodiscard]] ColouredModel coloured_model(double period_s, double error_time_s);

//! What EM fits (units for one joint: rad, rad/s, rad/s²).
struct ColouredParams {
  Vector3d x1{Vector3d::Zero()};      //!< mean of x(1) [rad; rad/s; rad]
  Matrix3d P1{Matrix3d::Identity()};  //!< covariance of x(1)
  double sigma_a2 = 1;                //!< σ_a²: input-acceleration noise [rad²/s⁴]
  double sigma_e2 = 1e-8;             //!< σ_e²: driving noise of e per sample [rad²]
  double R = 1e-8;                    //!< white part of y's error [rad²]
};

//! Smoothed moments, one per sample.
struct ColouredSmoother {
  std::vector<Vector3d> x_smooth, x_filter, x_pred;
  std::vector<Matrix3d> P_smooth, P_filter, P_pred, P_lag;
  double log_likelihood = 0;
};

//! Filter + RTS smoother with lag-one covariances (the algorithm of kinematic_kalman.hpp in
//! three states). y, u of length T ≥ 2. @throws std::invalid_argument on T < 2 or a
//! non-positive innovation variance or prediction covariance (naming the sample).
void coloured_smooth(const ColouredModel& m, const ColouredParams& p, const double* y,
                     const double* u, std::size_t T, ColouredSmoother& out);

//! EM stopping rule, as EmOptions.
struct ColouredEmOptions {
  int max_iterations = 500;            //!< M-steps at most [-]
  double tolerance_per_sample = 1e-7;  //!< stop when an iteration gains less [nats/sample]
  double min_variance = 1e-30;         //!< floor of the fitted variances [-]
};

//! Result of EM on one joint.
struct ColouredFit {
  ColouredParams params;
  std::vector<double> log_likelihood;  //!< per E-step, first = at the start
  int iterations = 0;
  bool converged = false;              //!< stopped by the tolerance
  ColouredSmoother smoother;           //!< under `params`
};

//! EM from `initial` (E-step coloured_smooth, M-step: σ_a² = tr(G⁻¹ Q̂_qq)/2, σ_e² = Q̂_ee,
//! R = eq. 43's R̂, x̂_1 = x̂_{1|T}, P_1 = P_{1|T}). @throws as coloured_smooth, or on
//! max_iterations < 0.
[[nodiscard]] ColouredFit fit_coloured_em(const ColouredModel& m, const ColouredParams& initial,
                                          const double* y, const double* u, std::size_t T,
                                          const ColouredEmOptions& options = {});

}  // namespace ilcan::estimation
