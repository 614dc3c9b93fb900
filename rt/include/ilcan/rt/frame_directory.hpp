// The frame vocabulary (drivers/frame_directory.hpp) of a robot configuration: every joint's
// drive and the IMU at their configured bus and node id, the master's heartbeat. The names
// below are the drivers' ones, so rt code says rt::FrameRole as before.
#pragma once

#include "ilcan/config/robot_config.hpp"
#include "ilcan/drivers/frame_directory.hpp"

namespace ilcan::rt {

using drivers::FrameDirectory;
using drivers::FrameKey;
using drivers::FrameRole;
using drivers::kImuDevice;
using drivers::kNoDevice;

//! The directory of cfg (configure time): joint j is device j, the IMU kImuDevice.
//! A device on no configured bus or with node id 0 is left out (a loaded configuration has
//! none). @throws std::invalid_argument for more than 32 buses.
[[nodiscard]] FrameDirectory make_frame_directory(const config::RobotConfig& cfg);

}  // namespace ilcan::rt
