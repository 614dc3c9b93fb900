// Trajectory specification → joint-space reference on the control-period grid (issue 4).
//
// Per sample t_j = j T of the Cartesian path (cartesian_path.hpp) with the tool orientation R*
// held fixed (ω = 0, ω̇ = 0):
//   q(t)   by solve_ik() on X* = (R*, p(t)), warm-started from q(t−T) + q̇T + q̈T²/2
//   q̇(t)  = J_WE⁻¹ [ṗ; 0]                        (6 × 6 full Jacobian)
//   q̈(t)  = J_WE⁻¹ ([p̈; 0] − J̇_WE q̇)             (J̇q̇ of eq. 33, KDL)
//   q⃛, q⁗ by 5-point central differences of q̈(·) at t ± h, t ± 2h off the grid (h = 20 µs,
//          q̈ there computed exactly as above): error O(h⁴ q⁽⁷⁾) for q⃛ and O(h⁴ q⁽⁸⁾) for q⁗
//          where smooth, O(h · jump of q⁽⁶⁾) next to a ramp end. Measured on the square:
//          halving h changes q⃛ by 1e-8 and q⁗ by 4e-7 of their peaks; both agree with
//          central differences of q and q̈ (tests/model/trajectory_test.cpp).
// and the checks that refuse a path (TrajectoryError naming the sample time [s], the sample
// index and, where a joint is at fault, "joint i" 1-based with its URDF name and the limit):
//   - the inverse kinematics does not converge (the target is out of the workspace);
//   - a position outside the URDF [lower, upper], a speed above the URDF velocity limit;
//   - J_WE near singular (smallest singular value below 1e-4);
//   - a step between samples larger than the velocity limit allows in one period (a branch
//     change of the inverse kinematics).
// Offline code: allocates the result, throws.
#pragma once

#include <stdexcept>
#include <string>

#include "ilcan/config/trajectory_config.hpp"
#include "ilcan/model/cartesian_path.hpp"
#include "ilcan/model/inverse_kinematics.hpp"
#include "ilcan/model/joint_trajectory.hpp"
#include "ilcan/model/robot_model.hpp"

namespace ilcan::model {

//! A path the robot cannot follow, or an invalid specification; what() says where and why.
class TrajectoryError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

//! Settings of make_trajectory().
struct TrajectoryOptions {
  IkOptions ik;                      //!< inverse kinematics (tolerances 1e-12 m / rad)
  double derivative_step_s = 2e-5;   //!< h of the q⃛, q⁗ stencil [s]
  double min_singular_value = 1e-4;  //!< smallest singular value of J_WE accepted [m or rad/rad]
};

//! The joint trajectory of a specification at sample period `period_s` [s] (the robot's
//! control period). Samples t_j = j T, j = 0…M−1, with t_{M−1} the first grid time at or after
//! the path's end. The held orientation is spec.rpy_WE_rad, or R_WE at the seed posture.
//! @throws TrajectoryError (a std::invalid_argument) for an invalid spec or period, or when the
//!         path is refused (see the file comment).
[[nodiscard]] JointTrajectory make_trajectory(const RobotModel& model,
                                              const config::TrajectorySpec& spec, double period_s);

//! Same from an already built path, held orientation R_WE, IK seed and options.
//! @throws TrajectoryError as above.
[[nodiscard]] JointTrajectory make_trajectory(const RobotModel& model, const CartesianPath& path,
                                              const Matrix3d& R_WE, const JointVector& q_seed,
                                              double period_s, const std::string& name,
                                              const TrajectoryOptions& options = {});

}  // namespace ilcan::model
