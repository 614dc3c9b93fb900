// The frames one control cycle puts on each bus of a robot configuration, from the default
// CiA 402 PDO mapping: per drive an RPDO (controlword + target torque, 4 bytes) and a TPDO
// (statusword + position actual + torque actual, 8 bytes); the IMU's two TPDOs (accelerometer,
// gyroscope, each with the sample counter, 8 bytes); the SYNC and the master's heartbeat
// (1 byte; it goes out every master.heartbeat_ms, so a worst-case cycle carries it) on every bus.
// CAN FD buses carry the PDOs as FD frames with bit rate switch.
#pragma once

#include <cstdint>
#include <vector>

#include "ilcan/config/robot_config.hpp"
#include "ilcan/drivers/bus_load.hpp"
#include "ilcan/drivers/can_frame.hpp"

namespace ilcan::rt {

//! One bus's share of a control cycle.
struct BusPlan {
  drivers::BusTiming timing;              //!< bit rates of the bus
  std::vector<drivers::CanFrame> frames;  //!< frames of one cycle (payload bytes zero)
  drivers::CycleLoad load;                //!< worst-case load of those frames
};

//! The plan of every bus, in configuration order.
[[nodiscard]] std::vector<BusPlan> cycle_plan(const config::RobotConfig& cfg);

//! Refuses a configuration with a bus over its load limit.
//! @throws config::ConfigError naming file:line of each such bus, its load and its limit.
void check_bus_budget(const config::RobotConfig& cfg);

}  // namespace ilcan::rt
