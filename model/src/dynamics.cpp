// M(q), C(q,q̇)q̇, G(q) through KDL's ChainDynParam.
#include "ilcan/model/dynamics.hpp"

#include <Eigen/Cholesky>
#include <cassert>

#include "workspace.hpp"

namespace ilcan::model {

JointMatrix mass_matrix(const RobotModel& model, ModelWorkspace& ws,
                        const JointVector& q) noexcept {
  assert(ws.belongs_to(model));
  (void)model;
  auto& s = ws.solvers();
  s.set(q);
  [[maybe_unused]] const int rc = s.dyn.JntToMass(s.qv.q, s.M);
  assert(rc >= 0);
  return s.M.data;
}

JointVector coriolis_torque(const RobotModel& model, ModelWorkspace& ws, const JointVector& q,
                            const JointVector& qd) noexcept {
  assert(ws.belongs_to(model));
  (void)model;
  auto& s = ws.solvers();
  s.set(q, qd);
  [[maybe_unused]] const int rc = s.dyn.JntToCoriolis(s.qv.q, s.qv.qdot, s.out);
  assert(rc >= 0);
  return s.out.data;
}

JointVector gravity_torque(const RobotModel& model, ModelWorkspace& ws,
                           const JointVector& q) noexcept {
  assert(ws.belongs_to(model));
  (void)model;
  auto& s = ws.solvers();
  s.set(q);
  [[maybe_unused]] const int rc = s.dyn.JntToGravity(s.qv.q, s.out);
  assert(rc >= 0);
  return s.out.data;
}

JointVector inverse_dynamics(const RobotModel& model, ModelWorkspace& ws, const JointVector& q,
                             const JointVector& qd, const JointVector& qdd) noexcept {
  return mass_matrix(model, ws, q) * qdd + coriolis_torque(model, ws, q, qd) +
         gravity_torque(model, ws, q);
}

JointVector forward_dynamics(const RobotModel& model, ModelWorkspace& ws, const JointVector& q,
                             const JointVector& qd, const JointVector& tau) noexcept {
  const JointMatrix M = mass_matrix(model, ws, q);
  const JointVector rhs = tau - coriolis_torque(model, ws, q, qd) - gravity_torque(model, ws, q);
  return M.llt().solve(rhs);
}

JointVector nominal_load_inertia(const RobotModel& model, ModelWorkspace& ws,
                                 const JointVector& q0) noexcept {
  return mass_matrix(model, ws, q0).diagonal();
}

}  // namespace ilcan::model
