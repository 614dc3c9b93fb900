// FK, Jacobians and J̇q̇ of E and S through the workspace's KDL solvers.
#include "ilcan/model/kinematics.hpp"

#include <cassert>

#include "workspace.hpp"

namespace ilcan::model {
namespace {

// [r]× such that skew(r) w = r × w.
Matrix3d skew(const Vector3d& r) noexcept {
  Matrix3d S;
  S << 0, -r.z(), r.y(), r.z(), 0, -r.x(), -r.y(), r.x(), 0;
  return S;
}

// Moves the reference point of a Jacobian from E's origin to a point at r (in W) from it:
// v_P = v_E + ω × r = v_E − [r]× ω.
Jacobian shift(const Jacobian& J_WE, const Vector3d& r_W) noexcept {
  Jacobian J = J_WE;
  J.topRows<3>() -= skew(r_W) * J_WE.bottomRows<3>();
  return J;
}

// The velocity-product term of a point at r from E's origin (rigid offset): with q̈ = 0,
// p̈_P = p̈_E + α × r + ω × (ω × r), α unchanged.
Vector6 shift_dot(const Vector6& Jdq_E, const Vector3d& w, const Vector3d& r_W) noexcept {
  Vector6 a = Jdq_E;
  a.head<3>() += Jdq_E.tail<3>().cross(r_W) + w.cross(w.cross(r_W));
  return a;
}

Isometry3d fk(ModelWorkspace& ws, const JointVector& q, int segments) noexcept {
  auto& s = ws.solvers();
  s.set(q);
  [[maybe_unused]] const int rc = s.fk.JntToCart(s.qv.q, s.frame, segments);
  assert(rc >= 0);
  return to_eigen(s.frame);
}

Jacobian jac_E(ModelWorkspace& ws, const JointVector& q) noexcept {
  auto& s = ws.solvers();
  s.set(q);
  [[maybe_unused]] const int rc = s.jac.JntToJac(s.qv.q, s.J);
  assert(rc >= 0);
  return s.J.data;
}

Vector6 jdq_E(ModelWorkspace& ws, const JointVector& q, const JointVector& qd) noexcept {
  auto& s = ws.solvers();
  s.set(q, qd);
  [[maybe_unused]] const int rc = s.jac_dot.JntToJacDot(s.qv, s.twist);
  assert(rc >= 0);
  Vector6 a;
  a << s.twist.vel(0), s.twist.vel(1), s.twist.vel(2), s.twist.rot(0), s.twist.rot(1),
      s.twist.rot(2);
  return a;
}

}  // namespace

Isometry3d pose_WE(const RobotModel& model, ModelWorkspace& ws, const JointVector& q) noexcept {
  assert(ws.belongs_to(model));
  (void)model;
  return fk(ws, q, -1);
}

Isometry3d pose_WS(const RobotModel& model, ModelWorkspace& ws, const JointVector& q) noexcept {
  return pose_WE(model, ws, q) * model.X_ES();
}

Isometry3d pose_WL(const RobotModel& model, ModelWorkspace& ws, const JointVector& q,
                   std::size_t body) noexcept {
  assert(ws.belongs_to(model));
  assert(body < model.bodies().size());
  (void)model;
  return fk(ws, q, static_cast<int>(body) + 1);
}

Jacobian jacobian_WE(const RobotModel& model, ModelWorkspace& ws, const JointVector& q) noexcept {
  assert(ws.belongs_to(model));
  (void)model;
  return jac_E(ws, q);
}

Jacobian jacobian_WS(const RobotModel& model, ModelWorkspace& ws, const JointVector& q) noexcept {
  const Isometry3d X_WE = pose_WE(model, ws, q);
  return shift(jac_E(ws, q), X_WE.linear() * model.X_ES().translation());
}

Vector6 jacobian_dot_qdot_WE(const RobotModel& model, ModelWorkspace& ws, const JointVector& q,
                             const JointVector& qd) noexcept {
  assert(ws.belongs_to(model));
  (void)model;
  return jdq_E(ws, q, qd);
}

Vector6 jacobian_dot_qdot_WS(const RobotModel& model, ModelWorkspace& ws, const JointVector& q,
                             const JointVector& qd) noexcept {
  return imu_kinematics(model, ws, q, qd).Jdot_qdot_WS;
}

ImuKinematics imu_kinematics(const RobotModel& model, ModelWorkspace& ws, const JointVector& q,
                             const JointVector& qd) noexcept {
  assert(ws.belongs_to(model));
  ImuKinematics k;
  const Isometry3d X_WE = fk(ws, q, -1);
  const Vector3d r_W = X_WE.linear() * model.X_ES().translation();
  const Jacobian J_WE = jac_E(ws, q);
  const Vector3d w = J_WE.bottomRows<3>() * qd;
  k.X_WS = X_WE * model.X_ES();
  k.J_WS = shift(J_WE, r_W);
  k.Jdot_qdot_WS = shift_dot(jdq_E(ws, q, qd), w, r_W);
  k.v_WS = k.J_WS.topRows<3>() * qd;
  k.w_WS = w;
  return k;
}

Vector3d acceleration_WS(const RobotModel& model, ModelWorkspace& ws, const JointVector& q,
                         const JointVector& qd, const JointVector& qdd) noexcept {
  const ImuKinematics k = imu_kinematics(model, ws, q, qd);
  return k.Jbar_WS() * qdd + k.Jbar_dot_qdot_WS();
}

Vector3d specific_force_S(const RobotModel& model, ModelWorkspace& ws, const JointVector& q,
                          const JointVector& qd, const JointVector& qdd) noexcept {
  const ImuKinematics k = imu_kinematics(model, ws, q, qd);
  const Vector3d a_W = k.Jbar_WS() * qdd + k.Jbar_dot_qdot_WS();
  return k.R_WS().transpose() * (a_W - gravity_W());
}

Vector3d angular_velocity_S(const RobotModel& model, ModelWorkspace& ws, const JointVector& q,
                            const JointVector& qd) noexcept {
  const Isometry3d X_WS = pose_WS(model, ws, q);
  const Jacobian J = jac_E(ws, q);
  return X_WS.linear().transpose() * (J.bottomRows<3>() * qd);
}

}  // namespace ilcan::model
