// The KDL solvers and arrays behind ModelWorkspace (private to the model library).
#pragma once

#include <kdl/chain.hpp>
#include <kdl/chaindynparam.hpp>
#include <kdl/chainfksolverpos_recursive.hpp>
#include <kdl/chainjnttojacdotsolver.hpp>
#include <kdl/chainjnttojacsolver.hpp>
#include <kdl/frames.hpp>
#include <kdl/jacobian.hpp>
#include <kdl/jntarray.hpp>
#include <kdl/jntarrayvel.hpp>
#include <kdl/jntspaceinertiamatrix.hpp>

#include "ilcan/model/robot_model.hpp"
#include "ilcan/model/types.hpp"

namespace ilcan::model {

//! Solvers keep references to `chain`, which the owning ModelWorkspace keeps alive; they are
//! never handed temporaries. Every array is sized here, once.
struct ModelWorkspace::Solvers {
  explicit Solvers(const KDL::Chain& chain);

  KDL::ChainFkSolverPos_recursive fk;   //!< positions of segment tips
  KDL::ChainJntToJacSolver jac;         //!< geometric Jacobian (base frame, tip point)
  KDL::ChainJntToJacDotSolver jac_dot;  //!< J̇q̇, hybrid representation
  KDL::ChainDynParam dyn;               //!< M(q), C(q,q̇)q̇, G(q)
  KDL::JntArrayVel qv;                  //!< input: qv.q [rad], qv.qdot [rad/s]
  KDL::JntArray out;                    //!< output torques [Nm]
  KDL::Jacobian J;                      //!< output Jacobian
  KDL::JntSpaceInertiaMatrix M;         //!< output inertia matrix
  KDL::Frame frame;                     //!< output pose
  KDL::Twist twist;                     //!< output J̇q̇

  //! Copies q (and q̇) into the solver inputs; sizes match, so nothing allocates.
  void set(const JointVector& q) noexcept { qv.q.data = q; }
  void set(const JointVector& q, const JointVector& qd) noexcept {
    qv.q.data = q;
    qv.qdot.data = qd;
  }
};

//! KDL frame → Eigen pose.
[[nodiscard]] inline Isometry3d to_eigen(const KDL::Frame& f) noexcept {
  Isometry3d X = Isometry3d::Identity();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) X.linear()(r, c) = f.M(r, c);
    X.translation()(r) = f.p(r);
  }
  return X;
}

}  // namespace ilcan::model
