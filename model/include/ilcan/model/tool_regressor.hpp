// The rigid-body regressor of a tool carried by the chain's tip E (issue 18, identification):
// the joint torques a rigid tool needs are linear in its 10 inertial parameters,
//   τ_tool(q, q̇, q̈) = Y(q, q̇, q̈) π,
//   π = (m, h_x, h_y, h_z, I_xx, I_xy, I_xz, I_yy, I_yz, I_zz)
// with m the mass [kg], h = m p_EC the first moment [kg m] and I the rotational inertia about
// E's origin [kg m^2], all in the axes of E (I = I_C + m (|c|² 1 − c cᵀ), c = p_EC).
//
// Newton–Euler of the tool in E's axes, with a = R_WEᵀ (p̈_WE − g_W) (the classical
// acceleration of E's origin less gravity), ω, α E's angular velocity and acceleration:
//   f = m a + α × h + ω × (ω × h)
//   n = I α + ω × (I ω) + h × a
// and τ = J_WEᵀ [R_WE f; R_WE n] (J_WE of kinematics.hpp: E's origin, world axes), so
// Y = J_WEᵀ diag(R_WE, R_WE) A(a, ω, α), A the 6 × 10 matrix of the two lines above.
// The motion comes from FK, J_WE and J̇_WE q̇ (kinematics.hpp): [p̈_WE; α] = J q̈ + J̇ q̇.
#pragma once

#include <Eigen/Core>

#include "ilcan/model/robot_model.hpp"
#include "ilcan/model/types.hpp"

namespace ilcan::model {

inline constexpr int kToolParameters = 10;  //!< m, h (3), I about E (6)
using ToolParameters = Eigen::Matrix<double, kToolParameters, 1>;      //!< π
using ToolRegressor = Eigen::Matrix<double, kJoints, kToolParameters>;  //!< Y

//! Names of π's entries, in order ("m", "h_x", …, "I_zz").
[[nodiscard]] const char* tool_parameter_name(int index) noexcept;

//! π of a tool with mass m [kg], centre of mass p_EC [m] and inertia about its centre of mass
//! I_C in E's axes [kg m^2] (parallel-axis theorem).
[[nodiscard]] ToolParameters tool_parameters(double mass, const Vector3d& p_EC,
                                             const Matrix3d& I_C) noexcept;

//! Y(q, q̇, q̈) (file comment). Does not allocate; the workspace must belong to the model.
[[nodiscard]] ToolRegressor tool_regressor(const RobotModel& model, ModelWorkspace& ws,
                                           const JointVector& q, const JointVector& qd,
                                           const JointVector& qdd) noexcept;

}  // namespace ilcan::model
