// The study of the paper's experiment (issue 8): for each ILC setting, iteration 0 from the
// initial tables (eq. 9–13), then `iterations` learning iterations; every run is the real
// controller in lockstep with the virtual robot (lockstep.hpp) writing a candump trace and the
// tracker CSV, every learn step the code of `ilcan learn` (run_analysis.hpp + ilc::learn_step).
// Settings run in parallel threads (--jobs). Same seed → the same results, bit for bit.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "ilcan/config/robot_config.hpp"
#include "ilcan/config/trajectory_config.hpp"
#include "ilcan/control/tables.hpp"
#include "ilcan/ilc/learn.hpp"
#include "ilcan/ilc/learn_state.hpp"
#include "ilcan/ilc/learning.hpp"
#include "ilcan/ilc/q_choice.hpp"
#include "ilcan/model/joint_trajectory.hpp"
#include "ilcan/model/robot_model.hpp"
#include "ilcan/sim/realism.hpp"
#include "ilcan/study/run_analysis.hpp"

namespace ilcan::study {

//! A reporting-only figure that needs the simulator's truth, where the run had none (a vcan run:
//! `ilcan sim` is another process): NaN, written as null in results.json, never 0.
inline constexpr double kUnknown = std::numeric_limits<double>::quiet_NaN();

struct ExperimentOptions {
  std::vector<ilc::Setting> settings;  //!< empty: all four, in the paper's order
  int iterations = 10;                 //!< learning iterations after run 0
  std::uint64_t seed = 1;              //!< the true robot and the noise
  double mismatch = 1.0;               //!< true vs nominal scale (sim::true_params)
  //! How real the virtual robot is (sim/realism.hpp). `paper` also leaves the configuration's
  //! tool out of the nominal model, as the study before issue 17 (no tool was configured).
  sim::Realism realism = sim::Realism::kReal;
  //! Effects of the preset switched off (sim::realism_effects(); `--realism-off`).
  std::vector<std::string> realism_off;
  //! The IMU delay the estimator compensates (estimation::EstimatorOptions::imu_known_delay_s)
  //! [s]; unset: the configured delay of the preset's IMU (sim::imu_configured_delay_s: its
  //! filter register, sampling and transport — what the integrator knows, not a seeded draw).
  std::optional<double> imu_delay_s;
  std::string out_dir = "ilcan-study"; //!< everything goes here
  int jobs = 2;                        //!< settings run in parallel
  bool divergence_guard = false;       //!< studies watch divergence instead of refusing it
  //! Q chosen per joint and setting by ilc::choose_q (the largest cut-off and order with β below
  //! its margin over `uncertainty`); false (default: measured better, README): q_cutoff_scale
  //! and q_order.
  bool auto_q = false;
  ilc::ModelUncertainty uncertainty{};  //!< of the automatic choice
  std::vector<int> auto_q_orders{2, 4};  //!< orders the automatic choice tries
  //! Q-filter cut-off of each joint as a multiple of its first anti-resonance [1] (auto_q
  //! false); the default is ilc::kDefaultQCutoffScale, where the hand choice is explained.
  std::array<double, model::kJoints> q_cutoff_scale = ilc::kDefaultQCutoffScale;
  int q_order = ilc::kDefaultQOrder;  //!< Butterworth order of Q1: 2 or 4 (auto_q false)
  ilc::UpdateForm update = ilc::UpdateForm::kIncrement;  //!< table update (ilc/learn.hpp)
  ilc::GainNorm gain_norm = ilc::GainNorm::kLiteral;     //!< ‖e_p‖₂ of eq. (31a)
  //! Start with an identification run (issue 18): the initial tables of the configuration are
  //! run once, the trace identified (identification/identify.hpp) and every setting's tables,
  //! learning and estimator use the identified model (identification/apply.hpp); the virtual
  //! robot stays the configuration's seeded one. Written to out_dir/identification/.
  bool identify = false;
  bool trust = false;  //!< per-joint trust (ilc::LearnOptions::trust)
  config::TrajectorySpec trajectory = config::default_square();
  //! Progress: called (from any thread, serialized) with one line per finished run.
  std::function<void(const std::string&)> progress;
};

//! One run of one setting.
struct RunSummary {
  int iteration = 0;
  bool ok = false;          //!< the run completed and was analysed
  std::string failure;      //!< why not (stop reason, refused learn step)
  double tcp_rms_mm = 0;
  double tcp_max_mm = 0;
  double imu_rms_mps2 = 0;
  double kkf_tcp_rms_mm = 0;
  double motor_tcp_rms_mm = 0;
  //! Per joint, from the simulator's ground truth (never used by the learning): RMS of the
  //! true load-side tracking error q_ld − q_l, and of the estimator's error q̂_l − q_l [rad].
  std::array<double, model::kJoints> true_rms_rad{};
  std::array<double, model::kJoints> estimate_rms_rad{};
  //! The robot's absolute inaccuracy in the TCP figures (kinematic_floor.hpp; the simulator's
  //! truth, for reporting only) [mm]: RMS of |FK_true(q) − FK_nominal(q)| over the run, of q_d
  //! (inside tcp_rms_mm) and of the true joints (inside kkf_ and motor_tcp_rms_mm); and the
  //! three figures scored through the true kinematics instead of the nominal ones (what
  //! joint-space learning and estimation can act on).
  double tcp_kinematic_floor_mm = kUnknown;
  double estimate_kinematic_floor_mm = kUnknown;
  double tcp_rms_true_kinematics_mm = kUnknown;
  double kkf_tcp_rms_true_kinematics_mm = kUnknown;
  double motor_tcp_rms_true_kinematics_mm = kUnknown;
  double gamma_u = 0;       //!< mean over joints of the gains used to learn from this run
  double gamma_r = 0;
  double wall_s = 0;        //!< run + analysis + learn [s]
  //! The estimator's diagnostics of this run (estimation/estimator_report.hpp; "" if none).
  std::string estimator_json;
};

struct SettingSummary {
  ilc::Setting setting{};
  std::vector<RunSummary> runs;
};

struct ExperimentResult {
  std::uint64_t seed = 0;
  double mismatch = 0;
  sim::Realism realism = sim::Realism::kReal;
  std::vector<std::string> realism_off;  //!< effects switched off
  double imu_delay_s = 0;                //!< the IMU delay the estimator compensated [s]
  int iterations = 0;
  std::vector<SettingSummary> settings;
  bool identified = false;       //!< the settings learned on an identified model
  double identified_payload_kg = 0, identified_payload_sigma_kg = 0;  //!< its tool mass ± σ
  double identification_tcp_rms_mm = 0;  //!< TCP RMS of the identification run (nominal tables)
  double kkf_em_tcp_rms_mm = 0;  //!< estimation quality at iteration 0 (first setting)
  double motor_tcp_rms_mm = 0;
  double estimate_kinematic_floor_mm = kUnknown;  //!< RunSummary's, same run [mm]
  double kkf_em_tcp_rms_true_kinematics_mm = kUnknown;
  double motor_tcp_rms_true_kinematics_mm = kUnknown;
  std::string estimator_json;  //!< the estimator's diagnostics at iteration 0 (first setting)
  double wall_s = 0;
};

//! The IMU delay the study's estimator compensates (ExperimentOptions::imu_delay_s) [s].
[[nodiscard]] double imu_delay_of(const ExperimentOptions& o);

//! Runs the study; writes per-run files under out_dir/<setting>/iter_<k>/ and results.json.
//! @throws std::runtime_error for a bad configuration or an unwritable directory.
//! The sensor-noise seed of run k of a study with seed `seed` (each run its own noise).
[[nodiscard]] std::uint64_t run_noise_seed(std::uint64_t seed, int k);

//! What a study does with its analysed run k in the run's directory: writes estimate.csv and
//! run.csv, fills rs's errors (rs.ok), and unless k is the last iteration learns T_k+1 with lo —
//! tables and state become run k+1's, learn_state.yaml is written, rs gets the mean gains.
//! @throws what learn_step throws; tables and state are unchanged then.
void record_and_learn(const config::RobotConfig& cfg, const model::RobotModel& robot,
                      const model::JointTrajectory& traj, ilc::Setting setting,
                      const ilc::LearnOptions& lo, const RunAnalysis& ra, int k, int iterations,
                      const std::filesystem::path& dir, control::Tables& tables,
                      ilc::LearnState& state, RunSummary& rs);

//! The learn options of every learn step of a setting's sequence (`--bus sim`, vcan and
//! `ilcan learn` alike): the guard as asked, saturated feedforward clamped, the update form and
//! gain norm, and Q: chosen by ilc::choose_q for the setting's learning side over the
//! trajectory's inertia range (auto_q), or of q_order at q_cutoff_scale × each joint's first
//! anti-resonance. `choice` (if given) receives the automatic choice.
[[nodiscard]] ilc::LearnOptions learn_options(const config::RobotConfig& cfg,
                                              const model::RobotModel& robot,
                                              const model::JointTrajectory& traj,
                                              ilc::Setting setting, const ExperimentOptions& o,
                                              std::array<ilc::QChoice, model::kJoints>* choice =
                                                  nullptr);

[[nodiscard]] ExperimentResult run_experiment(const config::RobotConfig& cfg,
                                              const ExperimentOptions& options);

//! The results.json text (schema in the README).
[[nodiscard]] std::string results_json(const ExperimentResult& r);

//! The terminal table: per setting and iteration, TCP RMS / max [mm], IMU RMS [m/s²].
[[nodiscard]] std::string results_table(const ExperimentResult& r);

//! A directory-safe name of a setting: "RefILC(L)+TrqILC(L)" → "RefILC_L_+TrqILC_L_".
[[nodiscard]] std::string setting_dir(ilc::Setting s);

}  // namespace ilcan::study
