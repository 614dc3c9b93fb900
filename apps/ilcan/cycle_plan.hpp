// The frames one control cycle puts on each bus of a robot configuration, from the default
// CiA 402 PDO mapping: per drive an RPDO (controlword + target torque, 4 bytes) and a TPDO
// (statusword + position actual + torque actual, 8 bytes); the IMU's two TPDOs (accelerometer,
// gyroscope with a sample counter, 8 bytes each); the SYNC on every bus.
#pragma once

#include <vector>

#include "ilcan/config/robot_config.hpp"
#include "ilcan/drivers/bus_load.hpp"
#include "ilcan/drivers/can_frame.hpp"

namespace ilcan::app {

struct BusPlan {
  drivers::BusTiming timing;              //!< bit rates of the bus
  std::vector<drivers::CanFrame> frames;  //!< frames of one cycle
};

[[nodiscard]] std::vector<BusPlan> cycle_plan(const config::RobotConfig& cfg);

}  // namespace ilcan::app
