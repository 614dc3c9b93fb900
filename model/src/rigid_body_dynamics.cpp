// RNEA and CRBA on the lumped 6-body chain; see rigid_body_dynamics.hpp. The simulator's fast
// path: every call below is fixed-size Eigen on the stack (3-vectors, 3×3 matrices).
#include "ilcan/model/rigid_body_dynamics.hpp"

#include <cmath>
#include <kdl/chain.hpp>
#include <kdl/frames.hpp>
#include <kdl/joint.hpp>
#include <kdl/segment.hpp>
#include <stdexcept>
#include <string>

#include "ilcan/model/ldlt.hpp"
#include "joint_rotation.hpp"
#include "workspace.hpp"  // to_eigen(KDL::Frame)

namespace ilcan::model {
namespace {

Vector3d to_eigen(const KDL::Vector& v) { return {v.x(), v.y(), v.z()}; }

//! [v]× : the cross-product matrix, [v]× u = v × u.
Matrix3d skew(const Vector3d& v) {
  Matrix3d S;
  S << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return S;
}

//! Adds a body with mass m, com c and rotational inertia I_C about c (axes of B), all in B.
void add_mass(RigidBodyDynamics::Body& b, double m, const Vector3d& c, const Matrix3d& I_C) {
  b.m += m;
  b.h += m * c;
  b.I += I_C + m * (c.squaredNorm() * Matrix3d::Identity() - c * c.transpose());
}

bool is_revolute(KDL::Joint::JointType t) {
  return t == KDL::Joint::RotAxis || t == KDL::Joint::RotX || t == KDL::Joint::RotY ||
         t == KDL::Joint::RotZ;
}

[[noreturn]] void fail(const RobotModel& model, const std::string& what) {
  throw std::invalid_argument("RigidBodyDynamics (" + model.source() + "): " + what);
}

//! cos q and sin q of every joint.
void cos_sin(const JointVector& q, JointVector& c, JointVector& s) noexcept {
  for (int k = 0; k < kJoints; ++k) {
    const double qk = q(k);  // one local: cos and sin pair into one sincos call
    c(k) = std::cos(qk);
    s(k) = std::sin(qk);
  }
}

}  // namespace

struct RigidBodyDynamics::Rotations {
  std::array<detail::JointRotation, kJoints> r;
  [[nodiscard]] const detail::JointRotation& operator[](std::size_t k) const noexcept {
    return r[k];
  }
};

RigidBodyDynamics::RigidBodyDynamics(const RobotModel& model, double payload_kg) {
  const KDL::Chain& chain = model.chain();
  const auto& bodies = model.bodies();
  if (bodies.size() != chain.getNrOfSegments()) {
    fail(model, "expected one body per chain segment, found " + std::to_string(bodies.size()) +
                    " bodies for " + std::to_string(chain.getNrOfSegments()) + " segments");
  }
  // X_acc: pose of the current segment's root in the last movable body frame (W before any).
  Isometry3d X_acc = Isometry3d::Identity();
  int k = -1;
  for (unsigned s = 0; s < chain.getNrOfSegments(); ++s) {
    const KDL::Segment& seg = chain.getSegment(s);
    const KDL::Joint& joint = seg.getJoint();
    const Isometry3d X0 = to_eigen(seg.pose(0.0));  // segment tip in its root at q = 0
    const BodyInertial& in = bodies[s];
    if (joint.getType() == KDL::Joint::Fixed) {
      X_acc = X_acc * X0;
      // A fixed child link rides on body k; one before the first joint never moves.
      if (k >= 0) {
        const Matrix3d& R = X_acc.linear();
        add_mass(bodies_[static_cast<std::size_t>(k)], in.mass, X_acc * in.p_LC,
                 R * in.I_C_L * R.transpose());
      }
      continue;
    }
    if (!is_revolute(joint.getType())) {
      fail(model, "joint '" + joint.getName() + "': only revolute and fixed joints are supported");
    }
    ++k;
    if (k >= kJoints) {
      fail(model, "expected " + std::to_string(kJoints) + " movable joints, found more");
    }
    // The joint rotates the segment about the line (origin o, axis a) of its root frame:
    // pose(q) = Rot_line(q) X0 = X0 Rot(a_L, q) when the line passes through the tip origin.
    const Vector3d a_P = to_eigen(joint.JointAxis()).normalized();
    const Vector3d o_L = X0.inverse() * to_eigen(joint.JointOrigin());
    if (o_L.norm() > 1e-9 * (1.0 + X0.translation().norm())) {
      fail(model, "joint '" + joint.getName() +
                      "': the axis must pass through the segment frame's origin, found an "
                      "offset of " +
                      std::to_string(o_L.norm()) + " m");
    }
    const Vector3d a = X0.linear().transpose() * a_P;
    const Isometry3d T = X_acc * X0;
    Joint& J = joints_[static_cast<std::size_t>(k)];
    J.a = a.normalized();
    J.p = T.translation();
    J.A = T.linear() * J.a * J.a.transpose();
    J.B = T.linear() - J.A;
    J.C = T.linear() * skew(J.a);
    J.axis = -1;
    if (T.linear() == Matrix3d::Identity()) {
      for (int i = 0; i < 3; ++i) {
        const bool unit =
            std::abs(J.a(i)) == 1.0 && J.a((i + 1) % 3) == 0.0 && J.a((i + 2) % 3) == 0.0;
        if (unit) {
          J.axis = i;
          J.sign = J.a(i);
        }
      }
    }
    Body& b = bodies_[static_cast<std::size_t>(k)];
    b = Body{};
    add_mass(b, in.mass, in.p_LC, in.I_C_L);
    X_acc = Isometry3d::Identity();
  }
  if (k != kJoints - 1) {
    fail(model,
         "expected " + std::to_string(kJoints) + " movable joints, found " + std::to_string(k + 1));
  }
  p_BE_ = X_acc.translation();  // the chain's tip E in the last body frame
  R_BE_ = X_acc.linear();
  const Isometry3d X_BS = X_acc * model.X_ES();
  p_BS_ = X_BS.translation();
  R_BS_ = X_BS.linear();
  last_without_payload_ = bodies_.back();
  set_payload(payload_kg);
}

void RigidBodyDynamics::set_payload(double payload_kg) {
  if (!std::isfinite(payload_kg) || payload_kg < 0) {
    throw std::invalid_argument("RigidBodyDynamics: payload must be >= 0 kg, found " +
                                std::to_string(payload_kg));
  }
  payload_kg_ = payload_kg;
  bodies_.back() = last_without_payload_;
  add_mass(bodies_.back(), payload_kg, p_BE_, Matrix3d::Zero());
  double m = 0.0;  // mass of the subtree of k
  for (std::size_t k = static_cast<std::size_t>(kJoints); k-- > 0;) {
    m += bodies_[k].m;
    const Vector3d& p = joints_[k].p;
    subtree_[k].mp = m * p;
    subtree_[k].shift = m * (p.squaredNorm() * Matrix3d::Identity() - p * p.transpose());
  }
}

void RigidBodyDynamics::rotations(const JointVector& q, Rotations& R) const noexcept {
  JointVector c, s;
  cos_sin(q, c, s);
  rotations(c, s, R);
}

void RigidBodyDynamics::rotations(const JointVector& cos_q, const JointVector& sin_q,
                                  Rotations& R) const noexcept {
  for (std::size_t k = 0; k < static_cast<std::size_t>(kJoints); ++k) {
    const Joint& J = joints_[k];
    detail::JointRotation& r = R.r[k];
    const double c = cos_q(static_cast<int>(k));
    const double s = sin_q(static_cast<int>(k));
    r.axis = J.axis;
    r.sign = J.sign;
    if (J.axis >= 0) {
      r.c = c;
      r.s = J.sign * s;
    } else {
      r.R.noalias() = J.A + c * J.B + s * J.C;
    }
  }
}

// Recursive Newton–Euler in body coordinates. Per body, about its origin O: with the classical
// acceleration a of O, angular velocity ω and acceleration ω̇,
//   f = m a + ω̇ × h + ω × (ω × h),   n = I ω̇ + ω × (I ω) + h × a,
// summed tip → base with f' = R f, n' = R n + p × f'; τ_k = a_kᵀ n_k. Gravity: a_W = −g_W.
void RigidBodyDynamics::rnea(const Rotations& R, const JointVector& qd, const JointVector* qdd,
                             bool gravity, JointVector& tau) const noexcept {
  std::array<Vector3d, kJoints> f;
  std::array<Vector3d, kJoints> n;
  Vector3d w_p = Vector3d::Zero();   // ω of the parent, in the parent frame [rad/s]
  Vector3d wd_p = Vector3d::Zero();  // ω̇ of the parent [rad/s^2]
  Vector3d a_p = gravity ? Vector3d(-gravity_W()) : Vector3d::Zero();  // a of its origin [m/s^2]
  for (std::size_t k = 0; k < static_cast<std::size_t>(kJoints); ++k) {
    const Joint& J = joints_[k];
    const Body& b = bodies_[k];
    const Vector3d& p = J.p;
    const Vector3d a_o = a_p + wd_p.cross(p) + w_p.cross(w_p.cross(p));
    const Vector3d w_in = R[k].apply_transpose(w_p);  // parent's ω in B_k
    const Vector3d wqd = J.a * qd(static_cast<int>(k));
    Vector3d wd = R[k].apply_transpose(wd_p) + w_in.cross(wqd);
    if (qdd != nullptr) wd += J.a * (*qdd)(static_cast<int>(k));
    const Vector3d w = w_in + wqd;
    const Vector3d a = R[k].apply_transpose(a_o);
    const Vector3d Iw = b.I * w;
    f[k] = b.m * a + wd.cross(b.h) + w.cross(w.cross(b.h));
    n[k] = b.I * wd + w.cross(Iw) + b.h.cross(a);
    w_p = w;
    wd_p = wd;
    a_p = a;
  }
  for (std::size_t k = static_cast<std::size_t>(kJoints); k-- > 0;) {
    tau(static_cast<int>(k)) = R[k].axis_dot(joints_[k].a, n[k]);
    if (k > 0) {
      const Vector3d fP = R[k].apply(f[k]);
      f[k - 1] += fP;
      n[k - 1] += R[k].apply(n[k]) + joints_[k].p.cross(fP);
    }
  }
}

// Composite rigid-body algorithm. Composite inertia of the subtree of k about B_k's origin,
// moved to the parent (R, p): h' = R h + m p,
//   I' = R I Rᵀ + 2 (p·Rh) 1 − p (Rh)ᵀ − (Rh) pᵀ + m (|p|² 1 − p pᵀ),
// m p and the last term constant (subtree_).
// Unit motion of joint i: momentum (a_i × h_i, I_i a_i), carried down like a force; M_ji = a_jᵀ n.
void RigidBodyDynamics::crba(const Rotations& R, JointMatrix& M) const noexcept {
  std::array<Body, kJoints> c = bodies_;
  for (std::size_t k = static_cast<std::size_t>(kJoints) - 1; k > 0; --k) {
    const Body& b = c[k];
    const Vector3d& p = joints_[k].p;
    const Vector3d hR = R[k].apply(b.h);
    Body& P = c[k - 1];
    const Matrix3d ph = p * hR.transpose();
    P.I += R[k].conjugate(b.I);
    P.I += (2.0 * p.dot(hR)) * Matrix3d::Identity() - ph - ph.transpose() + subtree_[k].shift;
    P.h += hR + subtree_[k].mp;
  }
  for (std::size_t i = 0; i < static_cast<std::size_t>(kJoints); ++i) {
    const Vector3d& a = joints_[i].a;
    Vector3d f = a.cross(c[i].h);
    Vector3d n = R[i].times_axis(c[i].I, a);
    const int ii = static_cast<int>(i);
    M(ii, ii) = a.dot(n);
    for (std::size_t j = i; j-- > 0;) {
      const Vector3d fP = R[j + 1].apply(f);
      n = R[j + 1].apply(n) + joints_[j + 1].p.cross(fP);
      f = fP;
      const int jj = static_cast<int>(j);
      M(jj, ii) = M(ii, jj) = R[j].axis_dot(joints_[j].a, n);
    }
  }
}

void RigidBodyDynamics::mass_matrix(const JointVector& q, JointMatrix& M) const noexcept {
  Rotations R;
  rotations(q, R);
  crba(R, M);
}

void RigidBodyDynamics::bias_torque(const JointVector& q, const JointVector& qd, bool gravity,
                                    JointVector& h) const noexcept {
  Rotations R;
  rotations(q, R);
  rnea(R, qd, nullptr, gravity, h);
}

void RigidBodyDynamics::gravity_torque(const JointVector& q, JointVector& G) const noexcept {
  Rotations R;
  rotations(q, R);
  rnea(R, JointVector::Zero(), nullptr, true, G);
}

void RigidBodyDynamics::inverse_dynamics(const JointVector& q, const JointVector& qd,
                                         const JointVector& qdd, JointVector& tau,
                                         bool gravity) const noexcept {
  Rotations R;
  rotations(q, R);
  rnea(R, qd, &qdd, gravity, tau);
}

void RigidBodyDynamics::mass_matrix_and_bias(const JointVector& q, const JointVector& qd,
                                             bool gravity, JointMatrix& M,
                                             JointVector& h) const noexcept {
  Rotations R;
  rotations(q, R);
  crba(R, M);
  rnea(R, qd, nullptr, gravity, h);
}

void RigidBodyDynamics::mass_matrix_and_bias(const JointVector& cos_q, const JointVector& sin_q,
                                             const JointVector& qd, bool gravity, JointMatrix& M,
                                             JointVector& h) const noexcept {
  Rotations R;
  rotations(cos_q, sin_q, R);
  crba(R, M);
  rnea(R, qd, nullptr, gravity, h);
}

void RigidBodyDynamics::factored_mass_matrix_and_bias(const JointVector& cos_q,
                                                      const JointVector& sin_q,
                                                      const JointVector& qd, bool gravity,
                                                      JointMatrix& LDLt,
                                                      JointVector& h) const noexcept {
  Rotations R;
  rotations(cos_q, sin_q, R);
  crba(R, LDLt);
  ldlt_in_place(LDLt);
  rnea(R, qd, nullptr, gravity, h);
}

void RigidBodyDynamics::last_body_motion(const Rotations& R, const JointVector& qd,
                                         const JointVector& qdd, Vector3d& w, Vector3d& wd,
                                         Vector3d& a) const noexcept {
  w.setZero();
  wd.setZero();
  a = -gravity_W();
  for (std::size_t k = 0; k < static_cast<std::size_t>(kJoints); ++k) {
    const Joint& J = joints_[k];
    const Vector3d a_o = a + wd.cross(J.p) + w.cross(w.cross(J.p));
    const Vector3d w_in = R[k].apply_transpose(w);
    const Vector3d wqd = J.a * qd(static_cast<int>(k));
    wd = R[k].apply_transpose(wd) + w_in.cross(wqd) + J.a * qdd(static_cast<int>(k));
    w = w_in + wqd;
    a = R[k].apply_transpose(a_o);
  }
}

Isometry3d RigidBodyDynamics::pose_WE(const JointVector& q) const noexcept {
  JointVector c, s;
  cos_sin(q, c, s);
  return pose_WE(c, s);
}

Isometry3d RigidBodyDynamics::pose_WE(const JointVector& cos_q,
                                      const JointVector& sin_q) const noexcept {
  Rotations R;
  rotations(cos_q, sin_q, R);
  Matrix3d R_WB = Matrix3d::Identity();
  Vector3d p_WB = Vector3d::Zero();
  for (std::size_t k = 0; k < static_cast<std::size_t>(kJoints); ++k) {
    p_WB += R_WB * joints_[k].p;
    R_WB = R[k].right_multiply(R_WB);
  }
  Isometry3d X = Isometry3d::Identity();
  X.linear() = R_WB * R_BE_;
  X.translation() = p_WB + R_WB * p_BE_;
  return X;
}

Vector3d RigidBodyDynamics::specific_force_S(const JointVector& q, const JointVector& qd,
                                             const JointVector& qdd) const noexcept {
  JointVector c, s;
  cos_sin(q, c, s);
  return specific_force_S(c, s, qd, qdd);
}

Vector3d RigidBodyDynamics::specific_force_S(const JointVector& cos_q, const JointVector& sin_q,
                                             const JointVector& qd,
                                             const JointVector& qdd) const noexcept {
  Rotations R;
  rotations(cos_q, sin_q, R);
  Vector3d w, wd, a;
  last_body_motion(R, qd, qdd, w, wd, a);
  // S rides on the last body: a_S = a_B + ω̇ × p_BS + ω × (ω × p_BS), −g_W already in a_B.
  return R_BS_.transpose() * (a + wd.cross(p_BS_) + w.cross(w.cross(p_BS_)));
}

Vector3d RigidBodyDynamics::angular_velocity_S(const JointVector& q,
                                               const JointVector& qd) const noexcept {
  JointVector c, s;
  cos_sin(q, c, s);
  return angular_velocity_S(c, s, qd);
}

Vector3d RigidBodyDynamics::angular_velocity_S(const JointVector& cos_q, const JointVector& sin_q,
                                               const JointVector& qd) const noexcept {
  Rotations R;
  rotations(cos_q, sin_q, R);
  Vector3d w = Vector3d::Zero();
  for (std::size_t k = 0; k < static_cast<std::size_t>(kJoints); ++k)
    w = R[k].apply_transpose(w) + joints_[k].a * qd(static_cast<int>(k));
  return R_BS_.transpose() * w;
}

}  // namespace ilcan::model
