// Rigid-body load-side dynamics of eq. (1), left-hand side without friction and contact:
//   M(q) q̈ + C(q, q̇) q̇ + G(q) = τ_l
// from KDL's ChainDynParam with gravity g_W = (0, 0, −9.81) m/s^2. KDL joint (rotor)
// inertias are 0: the motor inertias M_m belong to the elastic-joint model.
//
// None of these allocate or throw; the workspace must belong to the model (asserted).
#pragma once

#include "ilcan/model/robot_model.hpp"
#include "ilcan/model/types.hpp"

namespace ilcan::model {

//! Joint-space inertia matrix M(q) [kg m^2], symmetric positive definite.
[[nodiscard]] JointMatrix mass_matrix(const RobotModel& model, ModelWorkspace& ws,
                                      const JointVector& q) noexcept;

//! Coriolis and centrifugal torques C(q, q̇) q̇ [Nm] (KDL returns the product, not C).
[[nodiscard]] JointVector coriolis_torque(const RobotModel& model, ModelWorkspace& ws,
                                          const JointVector& q, const JointVector& qd) noexcept;

//! Gravity torques G(q) = ∂V/∂q [Nm], V = Σ m_i g z_Ci: the torque that holds the arm still.
[[nodiscard]] JointVector gravity_torque(const RobotModel& model, ModelWorkspace& ws,
                                         const JointVector& q) noexcept;

//! Inverse dynamics τ = M(q) q̈ + C(q, q̇) q̇ + G(q) [Nm].
[[nodiscard]] JointVector inverse_dynamics(const RobotModel& model, ModelWorkspace& ws,
                                           const JointVector& q, const JointVector& qd,
                                           const JointVector& qdd) noexcept;

//! Forward dynamics q̈ = M(q)⁻¹ (τ − C(q, q̇) q̇ − G(q)) [rad/s^2] (Cholesky of M).
[[nodiscard]] JointVector forward_dynamics(const RobotModel& model, ModelWorkspace& ws,
                                           const JointVector& q, const JointVector& qd,
                                           const JointVector& tau) noexcept;

//! Nominal load inertias of eq. (3): M_n,i = M_ii(q0) [kg m^2] at the home posture q0.
[[nodiscard]] JointVector nominal_load_inertia(const RobotModel& model, ModelWorkspace& ws,
                                               const JointVector& q0) noexcept;

}  // namespace ilcan::model
