// The trace interface of each configured bus, for the trace commands that read a trace with a
// robot configuration (decode, report): `--bus vcan0,vcan1,vcan2` in configuration order, else
// the configured interface names. Frames are then classified by drivers::FrameDirectory.
#pragma once

#include <string>
#include <vector>

#include "ilcan/config/robot_config.hpp"

namespace ilcan::app {

//! @throws UserError when --bus names another number of interfaces than cfg has buses.
[[nodiscard]] std::vector<std::string> trace_bus_names(const config::RobotConfig& cfg,
                                                       const std::string& bus_map,
                                                       const std::string& config_path);

}  // namespace ilcan::app
