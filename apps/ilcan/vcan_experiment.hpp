// `ilcan experiment --bus vcan0,vcan1,…`: the study of experiment.hpp with real processes on
// SocketCAN instead of the in-process lockstep (vcan_experiment.cpp).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "ilcan/config/robot_config.hpp"
#include "ilcan/study/experiment.hpp"

namespace ilcan::app {

struct VcanExperimentOptions {
  study::ExperimentOptions study;      //!< settings, iterations, seed, mismatch, out_dir, Q…
  std::string config_path;             //!< the robot configuration file the processes read
  std::vector<std::string> buses;      //!< interfaces of the configured buses, in order
  std::string ilcan_rt;                //!< ilcan-rt executable ("" = found beside this one)
  std::string candump = "candump";     //!< can-utils' candump (PATH lookup)
  std::vector<std::string> rt_args;    //!< extra ilcan-rt arguments (e.g. --priority 0)
  std::vector<std::string> sim_args;   //!< extra `ilcan sim` arguments (e.g. --step-us 250)
  double run_timeout_s = 300;          //!< ilcan-rt is interrupted after this long [s]
  std::uint32_t time_scale = 1;        //!< slow motion: ilcan-rt --time-scale, the analysis too
};

//! Runs the study: per setting and iteration `ilcan sim` on the buses, `candump -l` on them,
//! `ilcan-rt` playing the iteration's tables, then the learn step of `ilcan learn` on candump's
//! capture. Writes out_dir/<setting>/iter_<k>/ and out_dir/results.json (results_json's schema).
//! @throws std::runtime_error when a process cannot be started or a file is missing.
[[nodiscard]] study::ExperimentResult run_vcan_experiment(const config::RobotConfig& cfg,
                                                          const VcanExperimentOptions& o);

}  // namespace ilcan::app
