// Vocabulary of the model module: fixed-size joint-space vectors and matrices, spatial
// quantities, and the frames their names refer to.
//
// Frames (Drake-style monogram notation, p_WE = position of E's origin in W, R_WS = rotation
// of S in W, X_WE = pose, J_WE = Jacobian of E's origin, expressed in W):
//   W  world = the URDF base_link frame (gravity along -z_W)
//   E  end effector = the URDF tool0 frame (the TCP)
//   S  IMU sensor frame, fixed in E at the configured mounting (X_ES)
//   L  any link frame of the chain (a KDL segment tip)
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace ilcan::model {

//! Number of movable joints, fixed at compile time (the real-time path knows it too).
inline constexpr int kJoints = 6;

using JointVector = Eigen::Matrix<double, kJoints, 1>;            //!< q [rad], q̇ [rad/s], τ [Nm]
using JointMatrix = Eigen::Matrix<double, kJoints, kJoints>;      //!< M(q) [kg m^2]
using Jacobian = Eigen::Matrix<double, 6, kJoints>;               //!< rows: v [m/s] then ω [rad/s]
using TranslationalJacobian = Eigen::Matrix<double, 3, kJoints>;  //!< J̄: the rows of v only
using Vector6 = Eigen::Matrix<double, 6, 1>;                      //!< spatial [linear; angular]
using Eigen::Isometry3d;
using Eigen::Matrix3d;
using Eigen::Vector3d;

//! Standard gravity [m/s^2]. The paper's eq. (41) rounds it to 9.8.
inline constexpr double kStandardGravity = 9.81;

//! Gravity in W [m/s^2]: (0, 0, -9.81).
[[nodiscard]] inline Vector3d gravity_W() noexcept { return {0.0, 0.0, -kStandardGravity}; }

}  // namespace ilcan::model
