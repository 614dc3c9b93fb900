// Position inverse kinematics of the tool frame E: damped Newton (Levenberg–Marquardt) on the
// model's pose_WE and jacobian_WE, warm-started from a nearby posture (issue 4).
//
// Error of posture q against the target X*: e(q) = [p* − p_WE(q); log(R* R_WE(q)ᵀ)] (position
// [m] over the rotation vector [rad], both in W), so that ė = −J_WE q̇ to first order. Step:
//   Δq = J_WEᵀ (J_WE J_WEᵀ + λ² I)⁻¹ e,
// accepted when ‖e‖ decreases (then λ shrinks ×0.1, down to pure Newton), else retried with λ
// ×10. Near the solution it is Newton's method and converges quadratically: seeded with the
// previous 1 ms sample of the 1 m/s square it needs 2.2 error evaluations on average (at most
// 5) to reach 1e-12 m / rad. No joint limits are imposed here (the trajectory generator checks
// them and names the joint); the branch is the one the seed lies on.
// Offline code; allocation-free per call (fixed-size Eigen), never throws.
#pragma once

#include "ilcan/model/robot_model.hpp"
#include "ilcan/model/types.hpp"

namespace ilcan::model {

//! Settings of solve_ik().
struct IkOptions {
  double tolerance_m = 1e-12;     //!< converged when ‖p* − p‖ <= this [m]
  double tolerance_rad = 1e-12;   //!< … and the rotation error angle <= this [rad]
  int max_iterations = 100;       //!< evaluations of the error (accepted or not)
  double initial_damping = 1e-3;  //!< λ of the first step [m] (λ² regularizes J Jᵀ)
};

//! Outcome of solve_ik().
struct IkResult {
  JointVector q = JointVector::Zero();  //!< best posture found [rad]
  bool converged = false;               //!< both errors within tolerance
  int iterations = 0;                   //!< error evaluations used
  double position_error_m = 0;          //!< ‖p* − p_WE(q)‖ at q [m]
  double orientation_error_rad = 0;     //!< angle of R* R_WE(q)ᵀ at q [rad]
};

//! Pose error [p* − p; log(R* Rᵀ)] of X_WE against the target X_WE_target [m; rad].
[[nodiscard]] Vector6 pose_error(const Isometry3d& X_WE_target, const Isometry3d& X_WE) noexcept;

//! A posture q with X_WE(q) = X_WE_target, searched from q_seed (see the file comment).
//! Unreachable targets return converged = false with the closest posture found.
[[nodiscard]] IkResult solve_ik(const RobotModel& model, ModelWorkspace& ws,
                                const Isometry3d& X_WE_target, const JointVector& q_seed,
                                const IkOptions& options = {}) noexcept;

}  // namespace ilcan::model
