// Rough load-side estimate q̂_l^o of eq. (35) from motor-side signals, per joint.
//
// Reading implemented (units of elastic_joint.hpp: q_m [rad] and τ_m [Nm] at the motor, q_l
// [rad] at the load, K_J [Nm/rad] and D_J [Nm s/rad] load side). Eq. (3a) solved for the joint
// torque gives K_J (q_m/N − q_l) + D_J (q̇_m/N − q̇_l) = N τ_e with the motor-side balance
//   τ_e = τ_m − M̂_m q̈_md − D̂_m q̇_m − F̂_mc sgn(q̇_m),
// so (D̂_J s + K̂_J) q_l = K̂_J q_m/N + D̂_J q̇_m/N − N τ_e: eq. (35) exactly, N multiplying τ_e
// (the load-side joint torque is N times the motor-side one). Since the first two terms are
// (D̂_J s + K̂_J) q_m/N, the code evaluates the algebraically identical
//   q̂_l^o = q_m/N − (D̂_J s + K̂_J)⁻¹ [N τ_e]                                         (35')
// which needs no derivative of q_m in the D̂_J term. The measured q̈_m is replaced by the
// desired motor acceleration q̈_md, as the paper does.
//
// Discretization of the first-order lag 1/(D̂_J s + K̂_J) = (1/K̂_J)/(τ s + 1), τ = D̂_J/K̂_J:
// exact for an input that is linear between samples (first-order / triangle hold), i.e.
//   z_{k+1} = a z_k + [(1 − a) v_k + (v_{k+1} − v_k)(1 − τ(1 − a)/Δt)]/K̂_J,  a = e^{−Δt/τ},
// with z_0 = v_0/K̂_J (at rest). Unlike Tustin it is free of the alternating mode for τ ≪ Δt
// (typical: τ is well below a millisecond) and unlike ZOH it adds no half-sample delay;
// D̂_J = 0 gives the static z = v/K̂_J.
//
// Motor acceleration (DEVIATION from the paper, which replaces q̈_m by the desired q̈_md): by
// default q̈_m is the measured second difference of q_m, and τ_m is paired with it in time.
// Why: on the lockstep robot the motor-side loop puts a 200–300 Hz torque component on τ_m
// (joint 1 ±5 Nm, joint 6 ±0.05 Nm) that the motor inertia absorbs (M_m q̈_m), not the spring;
// with q̈_md all of it is read as joint torque, N Δτ/K̂_J — up to 1–4 rad on the wrist joints
// (N/K̂_J = 3 rad/Nm on joint 6). With the measured q̈_m the error is what the ±30 % M̂_m
// mismatch leaves of it. Timing: τ_m(k) is the torque acting from t_k to t_{k+1} (zero-order
// hold, the drive's torque actual 0x6077 at SYNC k; see trace_samples.hpp), and the central
// second difference (q_m(k+1) − 2 q_m(k) + q_m(k−1))/Δt² is the mean of the accelerations of
// the intervals k−1 and k, so τ_m(k−1) and τ_m(k) are averaged to match it.
// RoughEstimateOptions::motor_acceleration = kDesired gives the paper's eq. (35) literally.
// Friction (DEVIATION from the literal sgn, RoughEstimateOptions::coulomb_sign): the Coulomb
// term uses the nominal model's smoothed sign ElasticJoint::motor_coulomb_sign (tanh over
// N·0.01 rad/s, model/elastic_joint.hpp), the very function the feedforward of eq. (12) uses;
// the plant's friction has that shape too. With the exact sgn the rough estimate of a joint that
// moves slowly jumps by 2 N F̂_mc/K̂_J at every sign change of the noisy q̇_m: joint 6's rough
// error was 4.75 mrad rms where |q̇_m| < 0.5 rad/s against 0.30 mrad elsewhere (issue 19).
// CoulombSign::kExact is the paper's sgn.
// q̇_m and q̂̇_l^o are backward Euler differences (x_k − x_{k−1})/Δt, the first sample taking
// the value of the second.
#pragma once

#include <array>

#include <Eigen/Core>

#include "ilcan/model/elastic_joint.hpp"
#include "ilcan/model/joint_trajectory.hpp"
#include "ilcan/model/types.hpp"

namespace ilcan::estimation {

//! Which q̈_m eq. (35) uses (see the file comment).
enum class MotorAcceleration {
  kMeasured,  //!< central second difference of q_m, τ_m averaged over the two intervals
  kDesired,   //!< the paper: q̈_md as given, τ_m(k) as given
};

//! Which sgn(q̇_m) the Coulomb term of eq. (35) uses (see the file comment, "Friction").
enum class CoulombSign {
  kSmoothed,  //!< ElasticJoint::motor_coulomb_sign, the one the feedforward (eq. 12) uses
  kExact,     //!< the paper's sgn, 0 within coulomb_velocity_threshold_rad_s
};

//! Options of eq. (35).
struct RoughEstimateOptions {
  MotorAcceleration motor_acceleration = MotorAcceleration::kMeasured;
  CoulombSign coulomb_sign = CoulombSign::kSmoothed;
  //! With CoulombSign::kExact: sgn(q̇_m) is taken as 0 while |q̇_m| is below this (the
  //! Euler-differenced encoder signal chatters at rest) [rad/s], motor side.
  double coulomb_velocity_threshold_rad_s = 0.0;
};

//! Output of eq. (35) for all joints, kJoints × samples.
struct RoughEstimate {
  model::JointSeries q_l;   //!< q̂_l^o [rad], load side
  model::JointSeries qd_l;  //!< q̂̇_l^o, Euler difference of q̂_l^o [rad/s], load side
  model::JointSeries qd_m;  //!< q̇_m, Euler difference of q_m [rad/s], motor side
  //! The parts of the subtracted deflection (D̂_J s + K̂_J)⁻¹ N τ̂_e that the motor inertia and
  //! the Coulomb term contribute, (D̂_J s + K̂_J)⁻¹ N M̂_m q̈_m and (D̂_J s + K̂_J)⁻¹ N F̂_mc sgn
  //! [rad] (regressors of the parameter fit, load_estimator.hpp).
  model::JointSeries deflection_inertia;
  model::JointSeries deflection_coulomb;
};

//! z = (D̂_J s + K̂_J)⁻¹ v [rad] for a load-side torque v [Nm] (the discretization of the file
//! comment, at rest at the start).
[[nodiscard]] Eigen::VectorXd joint_lag(const model::ElasticJoint& joint, double period_s,
                                        const Eigen::VectorXd& v);

//! Backward Euler difference of each row: (x_k − x_{k−1})/Δt, column 0 = column 1 (a single
//! column gives zero). Units: those of x per second.
[[nodiscard]] model::JointSeries euler_velocity(const model::JointSeries& x, double period_s);
//! The same for one signal.
[[nodiscard]] Eigen::VectorXd euler_velocity(const Eigen::VectorXd& x, double period_s);

//! Eq. (35') for one joint: q̂_l^o [rad] from q_m [rad], τ_m [Nm], q̈_md [rad/s²] (motor side,
//! equal lengths) and q̇_m [rad/s] (Euler difference of q_m, passed in so it is computed once).
//! Preconditions (checked by the caller, rough_load_estimate): N > 0, K̂_J > 0, D̂_J ≥ 0.
[[nodiscard]] Eigen::VectorXd rough_load_position(const model::ElasticJoint& joint,
                                                  double period_s, const Eigen::VectorXd& q_m,
                                                  const Eigen::VectorXd& qd_m,
                                                  const Eigen::VectorXd& tau_m,
                                                  const Eigen::VectorXd& qdd_md,
                                                  const RoughEstimateOptions& options = {});

//! Central second difference of each row, (x_{k+1} − 2x_k + x_{k−1})/Δt², the end columns
//! taking their neighbours' value (fewer than 3 columns give zero) [units of x per s²].
[[nodiscard]] model::JointSeries second_difference(const model::JointSeries& x, double period_s);

//! Eq. (35) for all joints, plus the Euler velocities. qdd_md is used only with
//! MotorAcceleration::kDesired (it must have the right size in any case).
//! @throws std::invalid_argument when the series differ in length, are empty, the period is
//!         not a finite positive number, or a joint has N ≤ 0, K_J ≤ 0, D_J < 0 or a
//!         non-finite parameter (naming the joint).
[[nodiscard]] RoughEstimate rough_load_estimate(
    const std::array<model::ElasticJoint, model::kJoints>& joints, double period_s,
    const model::JointSeries& q_m, const model::JointSeries& tau_m,
    const model::JointSeries& qdd_md, const RoughEstimateOptions& options = {});

}  // namespace ilcan::estimation
