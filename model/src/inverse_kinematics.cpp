#include "ilcan/model/inverse_kinematics.hpp"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>

#include "ilcan/model/kinematics.hpp"

namespace ilcan::model {

Vector6 pose_error(const Isometry3d& X_WE_target, const Isometry3d& X_WE) noexcept {
  Vector6 e;
  e.head<3>() = X_WE_target.translation() - X_WE.translation();
  const Eigen::AngleAxisd aa(X_WE_target.linear() * X_WE.linear().transpose());
  e.tail<3>() = aa.axis() * aa.angle();
  return e;
}

IkResult solve_ik(const RobotModel& model, ModelWorkspace& ws, const Isometry3d& X_WE_target,
                  const JointVector& q_seed, const IkOptions& options) noexcept {
  IkResult r;
  r.q = q_seed;
  Vector6 e = pose_error(X_WE_target, pose_WE(model, ws, r.q));
  r.iterations = 1;
  auto done = [&](const Vector6& err) {
    return err.head<3>().norm() <= options.tolerance_m &&
           err.tail<3>().norm() <= options.tolerance_rad;
  };
  double lambda = options.initial_damping;
  constexpr double kMinDamping = 1e-9;  // below this the step is Newton's to machine precision
  constexpr double kMaxDamping = 1e3;   // beyond this the step is too short to matter
  while (!done(e) && r.iterations < options.max_iterations) {
    const Jacobian J = jacobian_WE(model, ws, r.q);
    Eigen::Matrix<double, 6, 6> A = J * J.transpose();
    A.diagonal().array() += lambda * lambda;
    const JointVector dq = J.transpose() * A.ldlt().solve(e);
    const JointVector q_try = r.q + dq;
    const Vector6 e_try = pose_error(X_WE_target, pose_WE(model, ws, q_try));
    ++r.iterations;
    if (e_try.allFinite() && e_try.norm() < e.norm()) {
      r.q = q_try;
      e = e_try;
      lambda = std::max(kMinDamping, 0.1 * lambda);
    } else {
      if (lambda >= kMaxDamping) break;  // no descent even along the gradient: a local minimum
      lambda *= 10;
    }
  }
  r.converged = done(e);
  r.position_error_m = e.head<3>().norm();
  r.orientation_error_rad = e.tail<3>().norm();
  return r;
}

}  // namespace ilcan::model
