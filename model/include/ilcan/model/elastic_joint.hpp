// Elastic-joint parameters of one joint and the decoupled linear model of eq. (3)/(5).
//
// Per joint (eq. 3, all scalars; motor side before the gear, load side after it):
//   M_m q̈_m + D_m q̇_m = τ_m − F_mc sgn(q̇_m) − (1/N)[K_J (q_m/N − q_l) + D_J (q̇_m/N − q̇_l)]
//   M_n q̈_l + D_l q̇_l = d_l + K_J (q_m/N − q_l) + D_J (q̇_m/N − q̇_l)
// Laplace-transformed with k(s) = D_J s + K_J, a(s) = M_m s² + (D_m + D_J/N²) s + K_J/N²,
// b(s) = M_n s² + (D_J + D_l) s + K_J and Δ(s) = a b − k²/N² =
//   M_m M_n s⁴ + J_d s³ + J_k s² + K_J (D_m + D_l/N²) s, with
//   J_d = M_m (D_J + D_l) + M_n (D_J/N² + D_m),
//   J_k = M_m K_J + M_n K_J/N² + (D_J + D_l) D_m + D_J D_l/N²,
// the transfer functions of eq. (5) are
//   P_mu = b/Δ         τ_m → q_m   (the motor-side disturbance −F_mc sgn(q̇_m) enters here too)
//   P_lu = k/(N Δ)     τ_m → q_l
//   P_md = k/(N Δ)     d_l → q_m   (the load-side column of the paper's P_md = [P_mu, ·])
//   P_ld = a/Δ         d_l → q_l   (the load-side column of P_ld = [P_lu, ·])
// The anti-resonance of P_mu (zeros of b) is ≈ √(K_J/M_n); the resonance (poles) is
// ≈ √(K_J (1/M_n + 1/(N² M_m))). Units: q_m [rad] at the motor, q_l [rad] at the load,
// τ_m [Nm] at the motor, d_l [Nm] at the load.
#pragma once

#include <array>
#include <cmath>

#include "ilcan/config/robot_config.hpp"
#include "ilcan/model/transfer_function.hpp"
#include "ilcan/model/types.hpp"

namespace ilcan::model {

//! Load-side speed v_s over which the Coulomb friction changes sign in the nominal model
//! [rad/s] (motor side: N·v_s). The one smoothed sign of the nominal model: the feedforward of
//! eq. (9)-(12) and the rough estimate of eq. (35) both use it (an exact sgn in eq. 35 against
//! a smoothed one in the feedforward and the plant put joint 6's rough error at 4.75 mrad where
//! |q̇_m| < 0.5 rad/s, issue 19). An exact sgn(q̇) also flips from sample to sample where a joint
//! barely moves (IK round-off in q̇ ≈ 1e-10: 386 flips in the square's 1294 samples on joint 1),
//! each a step the PID's derivative turned into a 6 Nm torque spike. The simulated plant's
//! friction has the same shape and speed (sim/plant.hpp, friction_velocity_rad_s).
inline constexpr double kCoulombSpeed_rad_s = 1.0e-2;

//! The smoothed sign tanh(v/v_s) of the nominal friction model [-].
[[nodiscard]] inline double smooth_sign(double v, double v_s) noexcept { return std::tanh(v / v_s); }

//! Nominal parameters of one elastic joint (eq. 1/3).
struct ElasticJoint {
  double gear_ratio = 1;     //!< N = motor angle / load angle [-]
  double motor_inertia = 0;  //!< M_m, motor + gear input [kg m^2] (motor side)
  double load_inertia = 0;   //!< M_n, nominal load inertia at the home posture [kg m^2]
  double stiffness = 0;      //!< K_J, joint stiffness [Nm/rad] (load side)
  double joint_damping = 0;  //!< D_J, joint damping [Nm s/rad] (load side)
  double load_damping = 0;   //!< D_l, load-side viscous friction [Nm s/rad]
  double motor_damping = 0;  //!< D_m, motor-side viscous friction [Nm s/rad]
  double load_coulomb = 0;   //!< F_lc, load-side Coulomb friction [Nm]
  double motor_coulomb = 0;  //!< F_mc, motor-side Coulomb friction [Nm]

  //! From a configured joint (its gear ratio and elastic parameters).
  //! @throws std::invalid_argument naming the joint and its line when N, M_m, M_n or K_J is not
  //!         > 0, or a damping or friction is negative or non-finite.
  [[nodiscard]] static ElasticJoint from_config(const config::JointConfig& joint);

  //! Undamped anti-resonance √(K_J/M_n)/(2π) [Hz]: the motor side's notch, the load locked.
  [[nodiscard]] double anti_resonance_hz() const noexcept;
  //! Undamped resonance √(K_J (1/M_n + 1/(N² M_m)))/(2π) [Hz]: motor and load in antiphase.
  [[nodiscard]] double resonance_hz() const noexcept;
  //! Motor and load as one rigid body, seen from the motor: M_m + M_n/N² [kg m^2].
  [[nodiscard]] double rigid_inertia_motor_side() const noexcept;
  //! Viscous damping of the rigid body, seen from the motor: D_m + D_l/N² [Nm s/rad].
  [[nodiscard]] double rigid_damping_motor_side() const noexcept;
  //! sgn of the load-side Coulomb term F_lc sgn(q̇_l), smoothed: tanh(q̇_l/v_s) [-].
  [[nodiscard]] double load_coulomb_sign(double qd_l) const noexcept {
    return smooth_sign(qd_l, kCoulombSpeed_rad_s);
  }
  //! sgn of the motor-side Coulomb term F_mc sgn(q̇_m), smoothed: tanh(q̇_m/(N v_s)) [-].
  [[nodiscard]] double motor_coulomb_sign(double qd_m) const noexcept {
    return smooth_sign(qd_m, gear_ratio * kCoulombSpeed_rad_s);
  }
};

//! The joints of a configuration, in order. @throws std::invalid_argument when it does not
//! have kJoints joints, or as ElasticJoint::from_config.
[[nodiscard]] std::array<ElasticJoint, kJoints> elastic_joints(const config::RobotConfig& cfg);

//! The four transfer functions of one joint, eq. (5).
struct DecoupledJoint {
  TransferFunction P_mu;  //!< τ_m → q_m [rad/Nm]
  TransferFunction P_lu;  //!< τ_m → q_l [rad/Nm]
  TransferFunction P_md;  //!< d_l → q_m [rad/Nm]
  TransferFunction P_ld;  //!< d_l → q_l [rad/Nm]
};

//! Their discrete equivalents at one period.
struct DiscreteDecoupledJoint {
  DiscreteTransferFunction P_mu;  //!< τ_m → q_m
  DiscreteTransferFunction P_lu;  //!< τ_m → q_l
  DiscreteTransferFunction P_md;  //!< d_l → q_m
  DiscreteTransferFunction P_ld;  //!< d_l → q_l
};

[[nodiscard]] TransferFunction P_mu(const ElasticJoint& j);  //!< b/Δ
[[nodiscard]] TransferFunction P_lu(const ElasticJoint& j);  //!< k/(NΔ)
[[nodiscard]] TransferFunction P_md(const ElasticJoint& j);  //!< k/(NΔ)
[[nodiscard]] TransferFunction P_ld(const ElasticJoint& j);  //!< a/Δ
[[nodiscard]] DecoupledJoint decoupled_model(const ElasticJoint& j);

//! All four discretized at period T (see transfer_function.hpp for the methods).
[[nodiscard]] DiscreteDecoupledJoint discretize(
    const DecoupledJoint& m, double period_s,
    Discretization method = Discretization::kZeroOrderHold);

//! The anti-resonance of a motor-side model: the lowest-frequency mode of its zeros (of
//! P_mu: natural frequency √(K_J/M_n), damping (D_J + D_l)/(2√(K_J M_n))). Frequency 0 when
//! there is none.
[[nodiscard]] Mode anti_resonance(const TransferFunction& P_mu);
//! The resonance: the lowest-frequency complex pole pair. Frequency 0 when there is none.
[[nodiscard]] Mode resonance(const TransferFunction& g);

}  // namespace ilcan::model
