// Feedforward design F1/F2 (eq. 7–8) and the iteration-0 updates and tables (eq. 9–13): offline
// operators on whole sampled trajectories, per joint, with the nominal decoupled model of eq. (3)
// (elastic_joint.hpp: k = D_J s + K_J, a, b = M_n s² + (D_J + D_l) s + K_J, Δ = a b − k²/N²).
//
// F1 = P̂_mu P̂_lu⁻¹ = N b/k is improper by one. It is realized with the trajectory's analytic
// derivatives as  q_md = N [q_ld + (1/k)(M_n q̈_ld + D_l q̇_ld)]  (b = k + M_n s² + D_l s): the
// only filter, the first-order low-pass 1/k, acts on the small deflection-driving torque, not
// on the whole position, so its discretization error scales with the deflection q_md/N − q_ld.
// Its derivatives q̇_md, q̈_md come from the same formula one and two orders higher (q⃛, q⁗).
//
// F2 = P̂_mu⁻¹ = Δ/b is improper by two. On q_md it is exact and filter-free: the nominal load
// then moves exactly as q_ld, so
//   F2 q_md = M_m q̈_md + D_m q̇_md + (1/N)(M_n q̈_ld + D_l q̇_ld).
// On the learned r_q (and on any motor motion x) it is
//   F2 x = M_m ẍ + D_m ẋ + (1/N)(K_J δ + D_J δ̇),   δ = (1/N)(1/b)(M_n ẍ + D_l ẋ),
//   δ̇ = (1/N)(s/b)(M_n ẍ + D_l ẋ)
// (δ = x/N − q_l: the nominal joint's deflection when the motor moves by x), with ẋ, ẍ from
// central differences of x: r_q is smooth after the Q filter (q_filter.hpp), the differences
// are second-order accurate (0.3 % at 20 Hz for T = 1 ms) and at rest at the ends.
// F2 vanishes on constants (Δ(0) = 0), so a static r_q needs no torque from the nominal model.
//
// Proper filters (1/k, 1/b, s/b) are discretized by Tustin (no delay; 0.13 % gain error at
// 20 Hz, T = 1 ms) and started in the steady state of their first input value (the system at
// rest before t = 0 with that input held): y = H(u − u(0)) + H(1) u(0).
//
// Iteration 0 (eq. 9–13), with M̂, Ĉ, Ĝ of the rigid-body model (dynamics.hpp), the configured
// D̂_l, F̂_lc, F̂_mc, and no external force (f_ext,d = 0):
//   τ̂_ld   = M̂(q_ld) q̈_ld + Ĉ(q_ld, q̇_ld) q̇_ld + Ĝ(q_ld) + D̂_l q̇_ld + F̂_lc sgn(q̇_ld)   (11)
//   r_q,0  = N K̂_J⁻¹ (τ̂_ld − M̂_n q̈_ld − D̂_l q̇_ld)                                   (9)
//   τ̂_md,0 = M̂_m q̈_md + D̂_m q̇_md + F̂_mc sgn(q̇_md),  q_md = q_md,0 = F1 q_ld          (12)
//   τ_ff,0 = τ̂_md,0 + N⁻¹ τ̂_ld                                                       (13)
//   τ_nl,0 = τ_ff,0 − F2 (q_md + r_q,0)                                               (10)
// Reading of eq. (10): the paper's "τ_ln,0 = τ_ff,0 − τ̂_ln,0" is taken as the learned update
// τ_nl,0 being the total nominal torque (13) minus what F2 already delivers for q̄_md,0
// (eq. 8's τ_ln = F2 q̄_md). Then the played feedforward F2 q̄_md,0 + τ_nl,0 is exactly the
// total nominal torque τ_ff,0 of eq. (13), whatever F2 does with r_q,0. sgn is smoothed: ElasticJoint::load_coulomb_sign / motor_coulomb_sign (model/elastic_joint.hpp), shared with eq. (35).
#pragma once

#include <array>
#include <cstdint>
#include <stdexcept>
#include <string>

#include <Eigen/Core>

#include "ilcan/config/robot_config.hpp"
#include "ilcan/control/tables.hpp"
#include "ilcan/model/elastic_joint.hpp"
#include "ilcan/model/joint_trajectory.hpp"
#include "ilcan/model/robot_model.hpp"
#include "ilcan/model/transfer_function.hpp"

namespace ilcan::ilc {

using Signal = Eigen::VectorXd;             //!< one joint's samples on the control grid
using model::JointSeries;                    //!< kJoints × M, column j = sample j
using NominalJoints = std::array<model::ElasticJoint, model::kJoints>;  //!< eq. (3) per joint

//! A tables entry out of the motor-side limits (position × N or torque). what() names the
//! joint, the sample, the column, the value and the limit.
class LimitError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

//! y = G u for a proper continuous G: Tustin at T, started in the steady state of u(0).
//! @throws std::invalid_argument when G is improper or has a pole at z = 1 (no steady state).
[[nodiscard]] Signal filter_from_rest_value(const model::TransferFunction& g, const Signal& u,
                                            double period_s);

//! N b/k applied to x given ẋ, ẍ: F1 (eq. 7) on q_ld, and the load-side reference learning
//! filter L_r = P̂_lu⁻¹ P̂_mu (eq. 22) on an error. Result motor side [rad] (or its derivative
//! when fed derivatives). @throws std::invalid_argument on size mismatch.
[[nodiscard]] Signal motor_from_load(const model::ElasticJoint& j, const Signal& x,
                                     const Signal& xd, const Signal& xdd, double period_s);

//! P̂_lu⁻¹ = F2 F1 on a load motion given its 1st…4th derivatives [rad/s … rad/s⁴]: the
//! motor torque [Nm] the nominal joint needs to move its load so (the position itself does not
//! enter: P̂_lu⁻¹ has a zero at s = 0). Also the load-side L_u = (P̂_lu s²)⁻¹ (eq. 26) on q̈_l.
[[nodiscard]] Signal torque_from_load_motion(const model::ElasticJoint& j, const Signal& xd,
                                             const Signal& xdd, const Signal& xddd,
                                             const Signal& xdddd, double period_s);

//! F2 = P̂_mu⁻¹ (eq. 8) on a motor motion given its velocity and acceleration [rad/s, rad/s²]:
//! the motor torque [Nm] (file comment). Also the motor-side L_u = (P̂_mu s)⁻¹ (eq. 26) on q̇_m.
[[nodiscard]] Signal torque_from_motor_motion(const model::ElasticJoint& j, const Signal& xd,
                                              const Signal& xdd, double period_s);

//! F1 and F2 of a desired trajectory, all joints.
struct MotorFeedforward {
  JointSeries q_md;    //!< F1 q_ld, motor-side desired position [rad] (eq. 7)
  JointSeries qd_md;   //!< its derivative [rad/s]
  JointSeries qdd_md;  //!< its 2nd derivative [rad/s²]
  JointSeries tau_md;  //!< F2 q_md [Nm] (eq. 8 with r_q = 0)
};

//! @throws std::invalid_argument when the trajectory is empty, its derivatives differ in size,
//!         or it has a non-finite value (naming derivative, joint and sample) or T ≤ 0.
[[nodiscard]] MotorFeedforward motor_feedforward(const NominalJoints& joints,
                                                 const model::JointTrajectory& traj);

//! F2 r_q [Nm] for a learned reference update (eq. 8), ṙ and r̈ by central differences.
[[nodiscard]] JointSeries reference_torque(const NominalJoints& joints, const JointSeries& r_q,
                                           double period_s);

//! The initial updates of eq. (9)–(13) and the signals they come from.
struct InitialUpdates {
  JointSeries tau_ld;  //!< τ̂_ld, nominal load-side inverse dynamics [Nm] (eq. 11)
  JointSeries r_q;     //!< r_q,0, motor side [rad] (eq. 9)
  JointSeries tau_ff;  //!< τ_ff,0, total nominal motor torque [Nm] (eq. 13)
  JointSeries tau_nl;  //!< τ_nl,0 = τ_ff,0 − F2 (q_md + r_q,0) [Nm] (eq. 10, file comment)
};

//! Eq. (9)–(13) for a desired trajectory (file comment). Joints are taken from the
//! configuration in order (`model::elastic_joints`), the rigid body from `robot`.
//! @throws as motor_feedforward and model::elastic_joints.
[[nodiscard]] InitialUpdates initial_updates(const config::RobotConfig& cfg,
                                             const model::RobotModel& robot,
                                             const model::JointTrajectory& traj);

//! Tables of iteration `iteration` from learned updates: qref = q_md + r_q and
//! tauff = F2 (q_md + r_q) + τ_nl (eq. 7, 8), with r_q and τ_nl recorded. Header: robot =
//! cfg.robot, trajectory = traj.name, sample period = traj.period_s, joints, iteration, samples.
//! @throws std::invalid_argument when sizes differ, the configuration does not have kJoints
//!         joints, or traj.period_s differs from the configured control period;
//! @throws LimitError naming the joint and sample of the first qref outside the motor-side
//!         position limits (load-side limits × N) or |tauff| above the torque limit — unless
//!         `clamped` is given: then tauff is saturated at ±limit (as the drive's 0x6072 would),
//!         τ_nl recorded so that it reproduces the played value, and *clamped counts the samples.
[[nodiscard]] control::Tables make_tables(const config::RobotConfig& cfg,
                                          const NominalJoints& joints,
                                          const model::JointTrajectory& traj,
                                          const JointSeries& r_q, const JointSeries& tau_nl,
                                          std::uint32_t iteration,
                                          std::size_t* clamped = nullptr);

//! Iteration-0 tables: make_tables with r_q,0 and τ_nl,0 of initial_updates, so that tauff is
//! τ_ff,0 of eq. (13). @throws as initial_updates and make_tables (LimitError names joint and
//! sample).
[[nodiscard]] control::Tables initial_tables(const config::RobotConfig& cfg,
                                             const model::RobotModel& robot,
                                             const model::JointTrajectory& traj);

//! Joint-valued tables column (sample-major) as a kJoints × M series.
[[nodiscard]] JointSeries series_from_column(const std::vector<double>& column,
                                             std::size_t samples);

}  // namespace ilcan::ilc
