// Forward kinematics, Jacobians and J̇q̇ of the tool frame E (tool0) and of the IMU frame S,
// all with respect to and expressed in the world frame W (see types.hpp for the frames).
//
// Jacobians stack translational over rotational rows: [v_WP; ω_W] = J_WP(q) q̇, where P is the
// reference point (E's or S's origin). The translational rows alone are J̄ of eq. (34).
// J̇q̇ is the velocity-product term of eq. (33): [p̈_WP; α_W] = J_WP q̈ + J̇_WP q̇, i.e. the
// classical (not spatial) acceleration of the point P. The IMU point's terms follow from the
// tool frame's by rigid-body kinematics with r = R_WE p_ES:
//   v_S = v_E + ω × r,   p̈_S = p̈_E + α × r + ω × (ω × r).
//
// None of these allocate or throw; the workspace must belong to the model (asserted).
#pragma once

#include <cstddef>

#include "ilcan/model/robot_model.hpp"
#include "ilcan/model/types.hpp"

namespace ilcan::model {

//! Pose of the tool frame E in W, X_WE(q).
[[nodiscard]] Isometry3d pose_WE(const RobotModel& model, ModelWorkspace& ws,
                                 const JointVector& q) noexcept;

//! Pose of the IMU frame S in W, X_WS(q) = X_WE(q) X_ES.
[[nodiscard]] Isometry3d pose_WS(const RobotModel& model, ModelWorkspace& ws,
                                 const JointVector& q) noexcept;

//! Pose of body `body` (index into model.bodies()) in W. body < model.bodies().size().
[[nodiscard]] Isometry3d pose_WL(const RobotModel& model, ModelWorkspace& ws, const JointVector& q,
                                 std::size_t body) noexcept;

//! Geometric Jacobian J_WE of E's origin [m/rad; rad/rad].
[[nodiscard]] Jacobian jacobian_WE(const RobotModel& model, ModelWorkspace& ws,
                                   const JointVector& q) noexcept;

//! Geometric Jacobian J_WS of S's origin.
[[nodiscard]] Jacobian jacobian_WS(const RobotModel& model, ModelWorkspace& ws,
                                   const JointVector& q) noexcept;

//! J̇_WE(q, q̇) q̇ [m/s^2; rad/s^2] (KDL ChainJntToJacDotSolver, hybrid representation).
[[nodiscard]] Vector6 jacobian_dot_qdot_WE(const RobotModel& model, ModelWorkspace& ws,
                                           const JointVector& q, const JointVector& qd) noexcept;

//! J̇_WS(q, q̇) q̇ of S's origin [m/s^2; rad/s^2].
[[nodiscard]] Vector6 jacobian_dot_qdot_WS(const RobotModel& model, ModelWorkspace& ws,
                                           const JointVector& q, const JointVector& qd) noexcept;

//! Everything eq. (40)–(41) needs of the IMU at one sample: A_j = J̄_WS, the velocity-product
//! term of b_j, and R_a = R_WS; plus the rotational rows for a gyroscope model.
struct ImuKinematics {
  Isometry3d X_WS{Isometry3d::Identity()};  //!< pose of S in W [m]
  Jacobian J_WS{Jacobian::Zero()};          //!< full Jacobian of S's origin
  Vector6 Jdot_qdot_WS{Vector6::Zero()};    //!< J̇_WS q̇ [m/s^2; rad/s^2]
  Vector3d v_WS{0, 0, 0};                   //!< velocity of S's origin in W [m/s]
  Vector3d w_WS{0, 0, 0};                   //!< angular velocity of S in W [rad/s]

  //! J̄ of eq. (34)/(40): translational rows [m/rad].
  [[nodiscard]] TranslationalJacobian Jbar_WS() const { return J_WS.topRows<3>(); }
  //! J̄̇ q̇ of eq. (34)/(40) [m/s^2].
  [[nodiscard]] Vector3d Jbar_dot_qdot_WS() const { return Jdot_qdot_WS.head<3>(); }
  //! R_a of eq. (41): R_WS.
  [[nodiscard]] Matrix3d R_WS() const { return X_WS.linear(); }
};

//! IMU kinematics at (q, q̇) in one pass (one FK, one Jacobian, one J̇q̇).
[[nodiscard]] ImuKinematics imu_kinematics(const RobotModel& model, ModelWorkspace& ws,
                                           const JointVector& q, const JointVector& qd) noexcept;

//! Acceleration of S's origin in W, p̈_WS = J̄_WS q̈ + J̄̇_WS q̇ [m/s^2] (eq. 33/34).
[[nodiscard]] Vector3d acceleration_WS(const RobotModel& model, ModelWorkspace& ws,
                                       const JointVector& q, const JointVector& qd,
                                       const JointVector& qdd) noexcept;

//! What an ideal accelerometer in S reads, f_a = R_WSᵀ (p̈_WS − g_W) [m/s^2]: eq. (41) solved
//! for f_a (at rest with z_S up it reads +9.81 along z_S).
[[nodiscard]] Vector3d specific_force_S(const RobotModel& model, ModelWorkspace& ws,
                                        const JointVector& q, const JointVector& qd,
                                        const JointVector& qdd) noexcept;

//! What an ideal gyroscope in S reads, ω_S = R_WSᵀ ω_WS [rad/s].
[[nodiscard]] Vector3d angular_velocity_S(const RobotModel& model, ModelWorkspace& ws,
                                          const JointVector& q, const JointVector& qd) noexcept;

}  // namespace ilcan::model
