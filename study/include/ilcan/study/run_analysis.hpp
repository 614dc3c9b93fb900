// From one run's files to what the learning needs and what the study reports: the candump trace
// decoded on the control grid (estimation/trace_samples.hpp), cropped to the samples the table
// played, the load-side estimate (eq. 35–43), and — when a ground-truth tracker CSV exists —
// the TCP errors against it (the paper's footnote: Euclidean distance) and the IMU error.
//
// Which trace samples are the table's: the controller (rt/controller.hpp) starts playing
// exactly kPlayDelaySamples + settle_cycles SYNCs after the first SYNC whose TPDOs all report
// operation enabled (it sees those TPDOs one cycle later, then holds sample 0 for
// settle_cycles + 1 cycles). Table sample s then commands the torque that acts from trace
// sample p + s to p + s + 1, and trace sample p + s carries the state at that SYNC — the
// zero-order-hold alignment the discrete models of the learning assume.
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "ilcan/config/robot_config.hpp"
#include "ilcan/control/tables.hpp"
#include "ilcan/estimation/load_estimator.hpp"
#include "ilcan/estimation/trace_samples.hpp"
#include "ilcan/ilc/learn.hpp"
#include "ilcan/model/joint_trajectory.hpp"
#include "ilcan/model/robot_model.hpp"

namespace ilcan::study {

//! Play start = first all-enabled sample + this + settle_cycles (see the file comment).
inline constexpr std::size_t kPlayDelaySamples = 2;

//! TCP and IMU errors of one run against the desired trajectory.
struct RunErrors {
  double tcp_rms_mm = 0;      //!< RMS of |p_tracker − p_WE,ref| [mm]
  double tcp_max_mm = 0;      //!< max of the same [mm]
  double imu_rms_mps2 = 0;    //!< RMS of |f_S,measured − f_S,desired| [m/s²]
  double kkf_tcp_rms_mm = 0;  //!< RMS of |p_WE(KKF-EM) − p_tracker| [mm]
  double motor_tcp_rms_mm = 0;  //!< RMS of |p_WE(rough, motor only) − p_tracker| [mm]
  bool have_tracker = false;  //!< the tracker numbers are valid
};

//! Everything one run yields.
struct RunAnalysis {
  estimation::TraceSamples samples;      //!< the table's samples of the trace
  std::size_t play_start = 0;            //!< trace sample of table sample 0
  estimation::EstimatorResult estimate;  //!< load-side states
  ilc::Measurements measured;            //!< what learn_step takes
  RunErrors errors;                      //!< against the reference (and the tracker)
  //! Per sample: tracker TCP, TCP error [m] (empty without a tracker)
  model::PointSeries p_tracker;
};

struct AnalysisOptions {
  std::vector<std::string> bus_interfaces;  //!< names of the configured buses in the trace
  std::size_t settle_cycles = 200;          //!< the controller's ControllerOptions::settle_cycles
  std::optional<std::size_t> play_start;    //!< known play start (else the rule above)
  std::uint32_t time_scale = 1;  //!< the run was in slow motion (TraceOptions::time_scale)
  estimation::EstimatorOptions estimator{};
};

//! Decodes, crops, estimates; tracker_csv may be "" (no ground truth).
//! @throws std::runtime_error / std::invalid_argument naming the file, sample and what.
[[nodiscard]] RunAnalysis analyse_run(const config::RobotConfig& cfg,
                                      const model::RobotModel& robot,
                                      const model::JointTrajectory& traj,
                                      const control::Tables& tables, const std::string& trace_path,
                                      const std::string& tracker_csv,
                                      const AnalysisOptions& options = {});

//! Writes the per-sample errors of a run as CSV (t_s, reference, tracker, KKF-EM, motor-only
//! TCP in mm, and the IMU specific force measured and desired) for the plots.
void write_run_csv(const std::string& path, const model::JointTrajectory& traj,
                   const model::RobotModel& robot, const RunAnalysis& run);

}  // namespace ilcan::study
