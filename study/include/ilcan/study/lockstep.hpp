// One run of the robot in lockstep: the real controller code of `ilcan-rt` (SDO boot from the
// configuration, then rt::Controller cycle by cycle) against the virtual robot (sim::DeviceRig
// with the elastic plant, drive emulators and IMU) on the in-process bus, driven by one virtual
// clock. Faster than real time and bit-for-bit repeatable for a given seed. Writes what a real
// run writes: the controller's candump trace, and the ground-truth tracker CSV.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "ilcan/config/robot_config.hpp"
#include "ilcan/control/tables.hpp"
#include "ilcan/model/types.hpp"
#include "ilcan/rt/controller.hpp"
#include "ilcan/sim/robot_physics.hpp"

namespace ilcan::study {

struct LockstepOptions {
  sim::PhysicsOptions physics{};          //!< the true robot, its start posture and sensors
  rt::ControllerOptions controller{};     //!< phases and supervisor thresholds
  std::string trace_path;                 //!< candump trace to write ("" = none)
  std::string tracker_path;               //!< tracker CSV to write ("" = none)
  std::uint64_t max_cycles = 0;           //!< safety bound (0: table + generous margin)
  bool record_truth = false;              //!< keep the true joint states (LockstepResult::truth)
};

//! The true joint state after one plant period: simulator ground truth, never on the bus (for
//! diagnostics of the estimator and the learning, like the tracker CSV).
struct TruthSample {
  double t_s = 0;          //!< simulated time of the SYNC that started the period [s]
  sim::JointVector q_l;    //!< load angles [rad]
  sim::JointVector q_m;    //!< motor angles, motor side [rad]
};

struct LockstepResult {
  bool completed = false;            //!< the table played and the robot shut down normally
  rt::StopReason stop{};             //!< why it stopped, when not completed
  std::string stop_text;             //!< describe(stop) or "completed"
  std::uint64_t cycles = 0;          //!< control cycles run
  std::int64_t play_start_cycle = -1;  //!< cycle the table started at
  std::uint64_t trace_frames = 0;    //!< frames written to the trace
  std::uint64_t trace_dropped = 0;   //!< frames the trace ring dropped (must be 0)
  std::uint64_t tracker_samples = 0; //!< tracker rows
  double wall_s = 0;                 //!< wall time of the run [s]
  double simulated_s = 0;            //!< simulated time [s]
  //! With record_truth: one row per plant period, row r aligned with tracker row r (the state
  //! at SYNC r + 1, i.e. trace sample r + 1).
  std::vector<TruthSample> truth;
};

//! Runs the tables on the virtual robot. The plant starts at rest at physics.initial_q_l (the
//! trajectory's first posture; default: the tables' first reference divided by the gear).
//! @throws what the configuration, tables or boot throw (before any cyclic frame is sent).
[[nodiscard]] LockstepResult run_lockstep(const config::RobotConfig& cfg,
                                          const control::Tables& tables,
                                          const LockstepOptions& options);

}  // namespace ilcan::study
