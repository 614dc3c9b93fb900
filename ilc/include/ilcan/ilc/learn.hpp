// One learn step of the two-stage ILC: from the measured run k on tables T_k to the updates
// r_q,k+1, τ_nl,k+1 (eq. 29–30), the tables T_k+1 (eq. 7–8), the new LearnState and a report.
//
//   e_k     = q_ld − q̂_l (load-side settings) or q_md − q_m (motor side), q_md = F1 q_ld
//   μ_k     = commanded torque − τ_nl,k                      (learning.hpp: reading of eq. 24)
//   e_p,k   = P̂_u μ_k − q_k                                  (24)
//   γ_k     = eq. (31) for the hybrid settings (γ_u,0 = 1, γ_r,0 = 0.2), fixed otherwise;
//             its ‖e_p‖₂ on e_p as the paper writes it (GainNorm::kLiteral, default), or on
//             Q e_p (GainNorm::kFiltered, beyond the paper: the band the torque update learns
//             from; measured no better, 27–35 % against 26–30 % of run 0 on eight robots)
//   the update, by default on the learned increment (UpdateForm::kIncrement, beyond the paper):
//   τ_nl,k+1 = τ_nl,0 + Q (τ_nl,k − τ_nl,0) + γ_u,k L_u Q e_p,k
//   r_q,k+1  = r_q,0  + Q (r_q,k  − r_q,0)  + γ_r,k L_r Q e_k
//   with x_0 = (r_q,0, τ_nl,0) the updates the sequence started from: by default the
//   model-based initial updates (eq. 9–10, feedforward.hpp) recomputed from the configuration
//   and the trajectory, which are what `ilcan tables init` wrote; or literally
//   (UpdateForm::kLiteral):
//   τ_nl,k+1 = Q τ_nl,k + γ_u,k L_u Q e_p,k                  (29)
//   r_q,k+1  = Q r_q,k  + γ_r,k L_r Q e_k                    (30)
//   The literal form low-passes the model-based part of the tables again in every run: on a
//   perfect model the tables then drift away from the right ones (the sharp Coulomb and
//   gravity features of τ_nl,0 and r_q,0 are smeared a little more each run); the increment
//   form filters only what was learned, and is the literal form's fixed point when x_0 = 0.
// with Q the joint's zero-phase filter (q_filter.hpp), cut-off LearnOptions::q_cutoff_hz or by
// default kDefaultQCutoffScale × the joint's first anti-resonance (model::anti_resonance of the
// nominal P_mu).
//
// Edge window: the offline operators (Q padding, steady-state filter starts, central
// differences) take a signal as having held its first and last value forever, while the plant
// starts from rest with the table's sample 0. A learned change at the first or last samples is
// then a step the learning model cannot see, learned back larger every run (seen: r_q(0) grew
// ~20× per iteration until τ_ff left the limits). So each update's change from run k is applied
// through a window w: 0 at the first and the last sample, rising C²-smoothly to 1 over
// the first half of the trajectory's rest before the motion, and falling the same way over the
// second half of the rest after it: x_k+1 = x_k + w·(x_new − x_k). The ends keep their
// iteration-0 values (consistent with rest) and are reached with zero slope.
//
// Divergence guard: when run k's RMS tracking error of a joint exceeds divergence_factor × the
// smallest RMS of that joint in any earlier run (kept in LearnState), learn_step throws
// DivergenceError and returns nothing (it writes no file in any case). Switch off with
// LearnOptions::divergence_guard = false.
#pragma once

#include <array>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "ilcan/config/robot_config.hpp"
#include "ilcan/control/tables.hpp"
#include "ilcan/ilc/convergence.hpp"
#include "ilcan/ilc/feedforward.hpp"
#include "ilcan/ilc/learn_state.hpp"
#include "ilcan/ilc/learning.hpp"
#include "ilcan/model/joint_trajectory.hpp"
#include "ilcan/model/robot_model.hpp"

namespace ilcan::ilc {

//! Measured signals of run k on the tables' sample grid (kJoints × M each).
struct Measurements {
  JointSeries q_l;         //!< load-side position estimate q̂_l [rad]
  JointSeries qd_l;        //!< load-side velocity estimate [rad/s]
  JointSeries qdd_l;       //!< load-side acceleration estimate [rad/s²]
  JointSeries q_m;         //!< motor position, encoders [rad]
  JointSeries qd_m;        //!< motor velocity, encoders [rad/s]
  JointSeries tau_cmd_Nm;  //!< commanded motor torque (PID + feedforward) [Nm]
  //! The estimator's own standard deviation of q̂_l [rad] (optional: empty = unknown); used by
  //! LearnOptions::trust.
  JointSeries q_l_std;
};

//! Default Q cut-off of each joint as a multiple of its first anti-resonance [1]: 0.6 for every
//! joint, below the paper's "beyond or around" the anti-resonance. Measured on the virtual robot
//! (the square, RefILC(L)+TrqILC(L), 10 iterations, TCP rms of run 10 / run 0, eight robots:
//! seeds 1–6 at mismatch 1, seed 1 at 0.5 and 1.5): at 0.5 35–63 %; at 0.55 33–55 %; at 0.6
//! 29–48 %; at 0.65 31–46 %; at 0.7 four of eight stop on a following error; at 0.75 or 1 (the
//! paper's) nearly all stop. Order 4 (sharper) at 0.5/0.6 stops or stalls some robots. What stays
//! after learning is mostly 5–10 Hz (joints 1–4) and, on joint 5, 10–20 Hz around its 16 Hz
//! anti-resonance, which the learning excites; the wrist joints' load-side estimates are the
//! worst (joint 6's estimate error exceeds its true tracking error).
//! With the update on the increment (issue 18, UpdateForm::kIncrement), which learns harder than
//! the literal form, 0.55 instead: hybrid run 10 / run 0 over seeds 1–8 at mismatch 0.5 / 1 /
//! 1.5: at 0.6 27–30 % / 26–30 % / 27–29 % where it ran but 5 of 8 stopped at 1.5; at 0.55
//! 28–34 % / 28–32 % / 29–105 % with 1 of 24 stopped (mismatch 1.5, seed 6); at 0.5 30–109 %
//! at 1.5 with 1 stopped and 30–33 % at 1.
inline constexpr std::array<double, model::kJoints> kDefaultQCutoffScale = {0.55, 0.55, 0.55,
                                                                            0.55, 0.55, 0.55};

//! Default Butterworth order of Q1 (q_filter.hpp).
inline constexpr int kDefaultQOrder = 2;

//! Which form the table update takes (file comment).
enum class UpdateForm {
  kIncrement,  //!< x_k+1 = x_0 + Q (x_k − x_0) + γ L Q e (default; beyond the paper)
  kLiteral,    //!< x_k+1 = Q x_k + γ L Q e, eq. (29)–(30) as written
};
//! Where eq. (31a)'s ‖e_p‖₂ is taken.
enum class GainNorm {
  kLiteral,   //!< on e_p as the paper writes it (default; mostly estimator noise, load side)
  kFiltered,  //!< on Q e_p, the band the torque update learns from (beyond the paper)
};
[[nodiscard]] std::string_view to_string(UpdateForm f) noexcept;  //!< "increment" | "literal"
[[nodiscard]] std::string_view to_string(GainNorm g) noexcept;    //!< "filtered" | "literal"
//! @throws std::invalid_argument naming the value and the accepted names.
[[nodiscard]] UpdateForm parse_update_form(std::string_view name);
[[nodiscard]] GainNorm parse_gain_norm(std::string_view name);

//! Options of the learning.
struct LearnOptions {
  UpdateForm update = UpdateForm::kIncrement;  //!< form of the table update (file comment)
  GainNorm gain_norm = GainNorm::kLiteral;     //!< ‖e_p‖₂ of eq. (31a) on e_p or on Q e_p
  //! Cut-off f_c of each joint's Q1 [Hz]; 0 = kDefaultQCutoffScale × its first anti-resonance.
  std::array<double, model::kJoints> q_cutoff_hz{};
  int q_order = kDefaultQOrder;  //!< Butterworth order of Q1: 2 or 4 (q_filter.hpp)
  //! Order of each joint's Q1 (0 = q_order), e.g. from choose_q (q_choice.hpp).
  std::array<int, model::kJoints> q_orders{};
  bool divergence_guard = true;    //!< refuse to learn from a diverged run
  double divergence_factor = 2.0;  //!< diverged: RMS error > factor × best RMS so far [1]
  std::size_t inertia_stride = 10;  //!< every n-th sample for the inertia range of β [samples]
  //! Per-joint trust (issue 18, beyond the paper; load-side settings): both gains of joint i are
  //! scaled by t_i = e_i² / (e_i² + σ_i²), e_i the RMS of its tracking error, σ_i the RMS of the
  //! estimator's own standard deviation (Measurements::q_l_std): a joint whose estimate is less
  //! certain than its error learns less, one whose estimate is as uncertain as its error half.
  bool trust = false;
  //! Saturate a learned feedforward beyond a joint's torque limit (counted in
  //! LearnResult::clamped_samples) instead of refusing the step with a LimitError.
  bool clamp_feedforward = false;
};

//! The Q filters of all joints for the options (defaults: kDefaultQCutoffScale).
//! @throws std::invalid_argument as ZeroPhaseLowPass, naming the joint.
[[nodiscard]] std::array<ZeroPhaseLowPass, model::kJoints> q_filters(const NominalJoints& joints,
                                                                     const LearnOptions& options,
                                                                     double period_s);

//! Report of one joint for run k.
struct JointReport {
  double rms_load_rad = 0;    //!< RMS of q_ld − q̂_l [rad]
  double max_load_rad = 0;    //!< max |q_ld − q̂_l| [rad]
  double rms_motor_rad = 0;   //!< RMS of q_md − q_m [rad]
  double max_motor_rad = 0;   //!< max |q_md − q_m| [rad]
  double ep_norm2 = 0;        //!< ‖e_p,k‖₂ as eq. (31a) takes it (LearnOptions::gain_norm)
                              //!< [rad/s² load side, rad/s motor side]
  double ep_rms = 0;          //!< RMS of e_p,k, unfiltered (same unit)
  double ep_filtered_rms = 0; //!< RMS of Q e_p,k (same unit)
  Gains gains;                //!< γ_r,k, γ_u,k used for this update (trust included)
  double trust = 1;           //!< t_i of LearnOptions::trust (1 when off) [1]
  double estimate_std_rad = 0;  //!< RMS of the estimator's σ of q̂_l (0: not given) [rad]
  double q_cutoff_hz = 0;     //!< Q1 cut-off [Hz]
  int q_order = 0;            //!< Q1 order
};

//! Report of one learn step.
struct LearnReport {
  std::uint32_t iteration = 0;  //!< run k learned from
  Setting setting = Setting::kHybridLoad;  //!< the setting
  std::array<JointReport, model::kJoints> joints{};  //!< per joint
  ConvergenceReport convergence;  //!< β_r, β_u, S_p and the warnings
};

//! Everything a learn step produces.
struct LearnResult {
  JointSeries r_q;        //!< r_q,k+1 [rad], motor side
  JointSeries tau_nl;     //!< τ_nl,k+1 [Nm]
  control::Tables tables;  //!< T_k+1 (iteration k+1)
  LearnState state;       //!< state after this step (iteration k+1)
  LearnReport report;     //!< report of run k
  std::size_t clamped_samples = 0;  //!< joint·samples of T_k+1 saturated at the torque limit
};

//! The guard refused: what() names every diverged joint with its RMS error, the best RMS and
//! the run it was seen in, and the factor.
class DivergenceError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

//! The updates x_0 = (r_q,0, τ_nl,0) a sequence started from (the increment form's base).
struct LearnBase {
  JointSeries r_q;     //!< r_q,0 [rad], motor side
  JointSeries tau_nl;  //!< τ_nl,0 [Nm]
};

//! One learn step (file comment). `base`: x_0 of the increment form; nullptr = the model's
//! initial updates (initial_updates(cfg, robot, traj)).
//! @throws std::invalid_argument also when base has another size than the trajectory.
//! @throws std::invalid_argument when sizes differ (naming the signal), the tables are not of
//!         iteration state.iteration or of another sample count, the setting differs from the
//!         state's, or a measured value is not finite (naming signal, joint and sample);
//! @throws DivergenceError (guard); LimitError when T_k+1 leaves the limits.
[[nodiscard]] LearnResult learn_step(const config::RobotConfig& cfg,
                                     const model::RobotModel& robot,
                                     const model::JointTrajectory& traj,
                                     const control::Tables& tables_k, const LearnState& state,
                                     Setting setting, const Measurements& measured,
                                     const LearnOptions& options = {},
                                     const LearnBase* base = nullptr);

}  // namespace ilcan::ilc
