// End-effector acceleration from the accelerometer (eq. 41) and the optimization-based inverse
// differential kinematics of eq. (36)–(40).
//
// Per sample j (eq. 38–40), with the rough estimates in place of the unknown q_l, q̇_l:
//   A_j = J̄_WS(q̂_l^o(j)) (translational rows of the IMU point's Jacobian) [m/rad],
//   b_j = p̈_WS(j) − J̄̇_WS(q̂_l^o(j), q̂̇_l^o(j)) q̂̇_l^o(j) [m/s²],
//   q̂̈_l(j) = argmin ½‖q̈ − Δq̂̇_l(j)‖²  s.t.  A_j q̈ = b_j
//           = Δq̂̇_l(j) + A_jᵀ (A_j A_jᵀ)⁻¹ (b_j − A_j Δq̂̇_l(j))                    (39)
// (eq. 39 regrouped: the minimum-norm correction of the desired acceleration Δq̂̇_l(j)).
//
// Reading of Δq̂̇_l(j) (eq. 38's text: it "also includes the accumulated acceleration estimation
// error not compensated from previous steps"): by default
//   Δq̂̇_l(j) = (q̂̇_l^o(j) − q̂̇_l(j−1))/Δt,
// the acceleration that takes the integrated velocity of eq. (37) to the rough velocity in one
// step, so in the directions A_j leaves free the integrated velocity follows the rough one and
// does not drift. The literal formula (q̂̇_l^o(j) − q̂̇_l^o(j−1))/Δt (the rough velocity's own
// increment, no feedback of the accumulated error) is IdkOptions::literal_increment.
// Eq. (37): q̂̇_l(j) = q̂̇_l(j−1) + q̂̈_l(j) Δt, starting from q̂̇_l(−1) = q̂̇_l^o(0).
//
// Gyroscope (DEVIATION from the paper, IdkOptions::use_gyroscope, OFF by default since the
// compliance fit of load_estimator.hpp: with it the gyro-aided form gave 0.625 mm TCP on the
// lockstep square, the paper's accelerometer-only form 0.289 mm — the gyro bias, 0.2 °/s,
// pins the integrated velocity with a bias whose double integral drifts ~2 mrad on joints 3
// and 5 and spoils the fit; it still wins on joints 1, 4, 6 alone): the 3-axis accelerometer constrains only 3 of the 6 joint directions; in the
// other 3 (the null space of J̄) eq. (39) copies Δq̂̇_l(j), i.e. the derivative of the rough
// velocity, which on the lockstep square is noise of 1.5–1.8 rad/s rms on joints 4 and 6 — the
// q̂̈_l error was 37–2100 rad/s² rms per joint against true accelerations of 2–24 rad/s², so
// EM learnt a large Q and the smoother followed the rough estimate (TCP: KKF-EM 0.70 mm vs
// motor-only 0.86 mm). The IMU's gyroscope gives ω_WS = R_WS w_S = J_ω q̇_l (the rotational
// rows of the IMU Jacobian): 3 more equations, at the velocity level, and for a non-singular
// 6-joint arm [J̄; J_ω] is square and invertible, so they fix exactly the 3 directions the
// accelerometer leaves free. They enter eq. (38) as 3 more constraints on q̂̈_l(j), that the
// integrated velocity of eq. (37) matches the gyroscope at sample j:
//   J_ω (q̂̇_l(j−1) + q̂̈_l(j) Δt) = R_WS w_S(j)   ⇔   J_ω q̂̈_l(j) = (ω_WS(j) − J_ω q̂̇_l(j−1))/Δt,
// stacked with eq. (40) (rotational rows times ℓ = gyro_row_scale_m) and solved by the same
// damped minimum-norm step around Δq̂̇_l(j) (which now only matters when damped). The gyro's
// white noise (0.5 °/s) differenced over one period is ~12 rad/s² in q̂̈_l, but it does not
// accumulate: the integrated velocity is the gyro's to 0.01 rad/s. Figures: see the lockstep
// test (tests/integration/estimator_lockstep_test.cpp) and load_estimator.hpp.
//
// Near a singularity of A_j the inverse is damped (damped least squares, Nakamura–Hanafusa /
// Maciejewski–Klein): (A Aᵀ + λ² I)⁻¹ with λ² = λ_max² (1 − (σ_min/ε)²) when σ_min < ε, else 0,
// σ_min the smallest singular value of A_j. Damping gives up the constraint exactly there.
#pragma once

#include <cstddef>

#include <Eigen/Core>

#include "ilcan/model/joint_trajectory.hpp"
#include "ilcan/model/kinematics.hpp"
#include "ilcan/model/robot_model.hpp"
#include "ilcan/model/types.hpp"

namespace ilcan::estimation {

//! Eq. (41): the acceleration of S's origin in W, p̈_WS = R_WS f_S + g_W [m/s²], from the
//! accelerometer's specific force f_S [m/s²] expressed in S.
[[nodiscard]] inline model::Vector3d acceleration_W_from_imu(const model::Matrix3d& R_WS,
                                                             const model::Vector3d& f_S) noexcept {
  return R_WS * f_S + model::gravity_W();
}

//! Options of eq. (38)–(39).
struct IdkOptions {
  //! ε: damping starts when the smallest singular value of A_j falls below this [m/rad].
  double singular_value_threshold = 0.02;
  //! λ_max: the damping reached at σ_min = 0 [m/rad].
  double max_damping = 0.02;
  //! Use the literal Δq̂̇_l(j) = (q̂̇_l^o(j) − q̂̇_l^o(j−1))/Δt instead of the default reading.
  bool literal_increment = false;
  //! Fuse the gyroscope (see "Gyroscope" in the file comment) when w_S is given. false (the
  //! default), or no w_S, is the paper's accelerometer-only eq. (38)–(40).
  bool use_gyroscope = false;
  //! ℓ: the rotational rows of the stacked 6 × 6 system are scaled by this length so both row
  //! blocks are in [m/rad]; it only matters where the damping engages [m].
  double gyro_row_scale_m = 0.5;
  //! Also return IdkResult::qdd_per_accel_bias (for the accelerometer bias fit of
  //! load_estimator.hpp).
  bool bias_sensitivity = false;
};

//! Eq. (39) at one sample.
struct IdkStep {
  model::JointVector qdd{model::JointVector::Zero()};  //!< q̂̈_l(j) [rad/s²]
  double condition_number = 1;  //!< cond(A_j A_jᵀ) = (σ_max/σ_min)² [-] (∞ when singular)
  double damping = 0;           //!< λ used [m/rad] (0: the exact eq. 39)
};

//! Eq. (39): minimum-norm change of `qdd_desired` [rad/s²] that satisfies A qdd = b, damped as
//! in the file comment. No allocation, no throw.
[[nodiscard]] IdkStep min_norm_acceleration(const model::TranslationalJacobian& A,
                                            const model::Vector3d& b,
                                            const model::JointVector& qdd_desired,
                                            const IdkOptions& options = {}) noexcept;

//! The gyro-aided step (file comment "Gyroscope"): minimum-norm change of `qdd_desired`
//! [rad/s²] that satisfies the stacked A qdd = b (A 6 × 6 [m/rad], b [m/s²]), damped as eq.
//! (39) with σ_min of the 6 × 6 A. No allocation, no throw.
[[nodiscard]] IdkStep min_norm_acceleration6(const Eigen::Matrix<double, 6, model::kJoints>& A,
                                             const Eigen::Matrix<double, 6, 1>& b,
                                             const model::JointVector& qdd_desired,
                                             const IdkOptions& options = {}) noexcept;

//! Eq. (37)–(41) over a run.
struct IdkResult {
  model::JointSeries qdd_l;         //!< q̂̈_l(j) of eq. (39) [rad/s²]
  model::JointSeries qd_l;          //!< q̂̇_l(j) of eq. (37) [rad/s]
  model::PointSeries pdd_WS;        //!< p̈_WS(j) of eq. (41) [m/s²]
  Eigen::VectorXd condition_number; //!< cond(A_j A_jᵀ) per sample [-]
  double max_condition_number = 1;  //!< its maximum over the run [-]
  std::size_t damped_samples = 0;   //!< samples where λ > 0 [-]
  //! Per joint, the run's mean of diag(Āᵀ(Ā Āᵀ)⁻¹Ā): how much of the joint's own direction the
  //! accelerometer's 3 rows constrain (1: fully, 0: not at all, the null space of eq. 39) [-].
  model::JointVector accel_observability{model::JointVector::Zero()};
  //! With IdkOptions::bias_sensitivity: ∂q̂̈_l(j)/∂b_S, the change of eq. (39)'s solution per
  //! accelerometer bias b_S [m/s²] in S (f_S − b_S used in eq. 41), −Aᵀ(A Aᵀ + λ²I)⁻¹ [R_WS; 0],
  //! rows 3i … 3i+2 of column j = joint i [rad/s² per m/s²] (18 × M; else empty).
  Eigen::MatrixXd qdd_per_accel_bias;
  //! With IdkOptions::bias_sensitivity and the gyroscope fused: ∂q̂̇_l(j)/∂b_ω, the change of the
  //! integrated velocity of eq. (37) per gyroscope bias b_ω [rad/s] in S (w_S − b_ω used; the
  //! gyro rows pin J_ω q̂̇_l to the gyro), −Aᵀ(A Aᵀ + λ²I)⁻¹ [0; ℓ R_WS], same layout [-]
  //! (18 × M; else empty).
  Eigen::MatrixXd qd_per_gyro_bias;
};

//! Runs eq. (41) and (39) at every sample with the rough estimates q̂_l^o [rad], q̂̇_l^o
//! [rad/s] in J̄, J̄̇q̇ and R_WS, and integrates eq. (37). Sizes are the caller's contract
//! (checked in estimate_load_states): q_l_rough, qd_l_rough kJoints × M, f_S 3 × M, M ≥ 1.
[[nodiscard]] IdkResult inverse_differential_kinematics(const model::RobotModel& model,
                                                        model::ModelWorkspace& ws,
                                                        double period_s,
                                                        const model::JointSeries& q_l_rough,
                                                        const model::JointSeries& qd_l_rough,
                                                        const model::PointSeries& f_S,
                                                        const IdkOptions& options = {});

//! The same with the gyroscope w_S [rad/s] in S (3 × M, or empty: accelerometer only), fused
//! as in the file comment when options.use_gyroscope.
[[nodiscard]] IdkResult inverse_differential_kinematics(const model::RobotModel& model,
                                                        model::ModelWorkspace& ws,
                                                        double period_s,
                                                        const model::JointSeries& q_l_rough,
                                                        const model::JointSeries& qd_l_rough,
                                                        const model::PointSeries& f_S,
                                                        const model::PointSeries& w_S,
                                                        const IdkOptions& options);

}  // namespace ilcan::estimation
