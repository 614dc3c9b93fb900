// The fast path of the load-side rigid-body dynamics, used by the simulator's plant:
//   M(q) q̈ + C(q, q̇) q̇ + G(q) = τ_l
// for the serial chain of a RobotModel, with an optional point payload at the TCP origin E.
// KDL (dynamics.hpp) stays the reference; tests/model/rigid_body_dynamics_test.cpp checks this
// against it to 1e-10 relative. Fixed sizes, no allocation, no exceptions after construction.
//
// What the constructor folds together (from the model's KDL chain and bodies()):
//   per movable joint k, the body frame B_k = the tip frame of the joint's segment, and
//     X_{B(k-1) B(k)}(q_k) = T_k · Rot(a_k, q_k)   (T_k: the fixed segments between the two
//                                                  joints and the joint's own X_PJ; a_k in B_k)
//   B_(-1) = W; fixed segments before the first movable joint do not move and are dropped.
//   per body k: mass m_k [kg], first moment h_k = m_k p_BC [kg m] and rotational inertia about
//   B_k's origin I_k [kg m^2] (axes of B_k), with every fixed child link merged in, and the
//   payload (a point mass at E's origin) merged into the last body.
//
// Algorithms (Featherstone, "Rigid Body Dynamics Algorithms", 2008; in body coordinates, with
// the classical acceleration of each body origin):
//   bias / inverse dynamics: recursive Newton–Euler (RNEA); gravity as a base acceleration −g_W
//   mass matrix: composite rigid-body algorithm (CRBA)
//   mass_matrix_and_bias: both, sharing one pass of joint rotations (one sincos per joint)
#pragma once

#include <array>

#include "ilcan/model/robot_model.hpp"
#include "ilcan/model/types.hpp"

namespace ilcan::model {

class RigidBodyDynamics {
 public:
  //! Precomputes the joint frames and lumped bodies of `model`; the model is not referenced
  //! afterwards. @throws std::invalid_argument for a prismatic joint (not supported here), a joint
  //! axis off its segment frame's origin, or a payload that is negative or not finite.
  explicit RigidBodyDynamics(const RobotModel& model, double payload_kg = 0.0);

  //! Replaces the payload point mass at E's origin [kg] (configure time).
  //! @throws std::invalid_argument when negative or not finite.
  void set_payload(double payload_kg);
  //! The payload point mass at E's origin [kg].
  [[nodiscard]] double payload_kg() const noexcept { return payload_kg_; }

  //! Joint-space inertia M(q) [kg m^2] (CRBA), payload included.
  void mass_matrix(const JointVector& q, JointMatrix& M) const noexcept;

  //! Bias torques h = C(q, q̇) q̇ + G(q) [Nm] (RNEA with q̈ = 0); G only when `gravity`.
  void bias_torque(const JointVector& q, const JointVector& qd, bool gravity,
                   JointVector& h) const noexcept;

  //! Gravity torques G(q) [Nm] (RNEA with q̇ = q̈ = 0).
  void gravity_torque(const JointVector& q, JointVector& G) const noexcept;

  //! Inverse dynamics τ = M(q) q̈ + C(q, q̇) q̇ + G(q) [Nm] (RNEA); G only when `gravity`.
  void inverse_dynamics(const JointVector& q, const JointVector& qd, const JointVector& qdd,
                        JointVector& tau, bool gravity = true) const noexcept;

  //! M(q) and h(q, q̇) together, sharing the joint rotations: what a forward-dynamics step needs.
  void mass_matrix_and_bias(const JointVector& q, const JointVector& qd, bool gravity,
                            JointMatrix& M, JointVector& h) const noexcept;
  //! The same from cos q and sin q instead of q: a caller that moves q by small increments (the
  //! plant's RK4 stages) can update them without a sincos per joint.
  void mass_matrix_and_bias(const JointVector& cos_q, const JointVector& sin_q,
                            const JointVector& qd, bool gravity, JointMatrix& M,
                            JointVector& h) const noexcept;
  //! The same with M factored in place as L D Lᵀ (ldlt.hpp) between the two passes, where its
  //! chain of divisions overlaps the bias pass: what the plant's forward dynamics needs.
  void factored_mass_matrix_and_bias(const JointVector& cos_q, const JointVector& sin_q,
                                     const JointVector& qd, bool gravity, JointMatrix& LDLt,
                                     JointVector& h) const noexcept;

  // Sensors of the simulator, through the same joint rotations (not KDL's solvers: ≈ 20× less;
  // tests/model/rigid_body_dynamics_test.cpp checks them against kinematics.hpp).
  //! Pose X_WE(q) of the chain's tip E.
  [[nodiscard]] Isometry3d pose_WE(const JointVector& q) const noexcept;
  //! Specific force of the IMU frame S (fixed in E at the model's X_ES) in S [m/s^2]:
  //! R_WSᵀ (p̈_WS − g_W) at (q, q̇, q̈), as kinematics.hpp's specific_force_S (eq. 41).
  [[nodiscard]] Vector3d specific_force_S(const JointVector& q, const JointVector& qd,
                                          const JointVector& qdd) const noexcept;
  //! Angular velocity of S in S [rad/s].
  [[nodiscard]] Vector3d angular_velocity_S(const JointVector& q,
                                            const JointVector& qd) const noexcept;
  //! The three sensors from cos q and sin q instead of q (the plant keeps them for its state).
  [[nodiscard]] Isometry3d pose_WE(const JointVector& cos_q,
                                   const JointVector& sin_q) const noexcept;
  [[nodiscard]] Vector3d specific_force_S(const JointVector& cos_q, const JointVector& sin_q,
                                          const JointVector& qd,
                                          const JointVector& qdd) const noexcept;
  [[nodiscard]] Vector3d angular_velocity_S(const JointVector& cos_q, const JointVector& sin_q,
                                            const JointVector& qd) const noexcept;

  //! One lumped body: mass properties about its frame's origin, in its frame's axes.
  struct Body {
    double m = 0;                  //!< mass [kg]
    Vector3d h{0, 0, 0};           //!< first moment m p_BC [kg m]
    Matrix3d I{Matrix3d::Zero()};  //!< rotational inertia about B's origin [kg m^2]
  };
  //! The lumped body of movable joint k, payload included for the last one (for tests).
  [[nodiscard]] const Body& body(int k) const noexcept {
    return bodies_[static_cast<std::size_t>(k)];
  }

 private:
  //! The fixed part of a joint: R_{B(k-1)B(k)}(q) = A + cos q · B + sin q · C (Rodrigues with
  //! T_k's rotation folded in), p = T_k's translation (the axis passes through B_k's origin).
  struct Joint {
    Matrix3d A{Matrix3d::Zero()};  //!< R_T a aᵀ
    Matrix3d B{Matrix3d::Zero()};  //!< R_T (1 − a aᵀ)
    Matrix3d C{Matrix3d::Zero()};  //!< R_T [a]×
    Vector3d p{0, 0, 0};           //!< origin of B_k in B_(k-1) [m]
    Vector3d a{0, 0, 1};           //!< joint axis in B_k (unit)
    //! Elementary joint (T_k's rotation exactly 1, a = σ e_i exactly: every joint of a
    //! ROS-Industrial URDF): i, else −1. Its rotation is then one by σ q about e_i.
    int axis = -1;
    double sign = 1.0;  //!< σ
  };
  //! Rotations R_{B(k-1)B(k)}(q_k) of every joint (defined in the .cpp).
  struct Rotations;

  void rotations(const JointVector& q, Rotations& R) const noexcept;
  void rotations(const JointVector& cos_q, const JointVector& sin_q, Rotations& R) const noexcept;
  void rnea(const Rotations& R, const JointVector& qd, const JointVector* qdd, bool gravity,
            JointVector& tau) const noexcept;
  void crba(const Rotations& R, JointMatrix& M) const noexcept;
  //! ω, ω̇ [rad/s, rad/s^2] and the origin's classical acceleration minus g [m/s^2] of the last
  //! body, in its axes (RNEA's forward pass with gravity as a base acceleration).
  void last_body_motion(const Rotations& R, const JointVector& qd, const JointVector& qdd,
                        Vector3d& w, Vector3d& wd, Vector3d& a) const noexcept;

  std::array<Joint, kJoints> joints_{};
  std::array<Body, kJoints> bodies_{};  //!< payload folded into the last one
  //! What CRBA adds moving the subtree of joint k (mass m, payload included) to its parent that
  //! does not depend on q: m p_k and m (|p_k|² 1 − p_k p_kᵀ). Set with the payload.
  struct Subtree {
    Vector3d mp{0, 0, 0};
    Matrix3d shift{Matrix3d::Zero()};
  };
  std::array<Subtree, kJoints> subtree_{};
  Body last_without_payload_;            //!< bodies_.back() before the payload
  Vector3d p_BE_{0, 0, 0};               //!< E's origin in the last body frame [m]
  Matrix3d R_BE_{Matrix3d::Identity()};  //!< E's axes in the last body frame
  Vector3d p_BS_{0, 0, 0};               //!< the IMU frame S's origin in the last body frame [m]
  Matrix3d R_BS_{Matrix3d::Identity()};  //!< S's axes in the last body frame
  double payload_kg_ = 0.0;
};

}  // namespace ilcan::model
