// The robot configuration: buses, joints and the IMU, loaded from YAML and validated.
// Every problem is reported with file:line, the key, and what was expected; unknown keys
// are errors. (The Bus devices issue extends the joint and IMU entries.)
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace ilcan::config {

//! One CAN bus of the robot.
struct BusConfig {
  std::string name;                  //!< logical name used by joints ("can0")
  std::string interface;             //!< OS interface (defaults to name)
  std::uint32_t bitrate = 1'000'000; //!< nominal (arbitration) bit rate [bit/s]
  std::uint32_t fd_data_bitrate = 0; //!< CAN FD data bit rate [bit/s]; 0 = classic bus
  double load_limit = 0.8;           //!< largest allowed fraction of the period the bus is busy
  int line = 0;                      //!< line in the file (1-based), for messages
};

//! One joint's drive.
struct JointConfig {
  std::string name;       //!< joint name ("j1")
  std::string bus;        //!< name of its bus
  std::uint8_t node = 0;  //!< CANopen node id 1..127
  int line = 0;           //!< line in the file (1-based)
};

//! The end-effector IMU node.
struct ImuConfig {
  std::string bus;        //!< name of its bus
  std::uint8_t node = 0;  //!< CANopen node id 1..127
  int line = 0;           //!< line in the file (1-based)
};

//! A validated robot configuration.
struct RobotConfig {
  std::string source;                     //!< file it came from
  std::string robot;                      //!< robot name
  std::uint32_t control_period_us = 1000; //!< control period [µs]
  std::vector<BusConfig> buses;           //!< buses, in file order
  std::vector<JointConfig> joints;        //!< joints, in file order
  std::optional<ImuConfig> imu;           //!< IMU, when fitted

  //! Index of the bus called name, or buses.size() when there is none.
  [[nodiscard]] std::size_t bus_index(std::string_view name) const noexcept;
};

//! Everything wrong with a configuration file, one problem per line of what().
class ConfigError : public std::runtime_error {
 public:
  explicit ConfigError(std::vector<std::string> problems);
  [[nodiscard]] const std::vector<std::string>& problems() const noexcept { return problems_; }

 private:
  std::vector<std::string> problems_;
};

//! Loads and validates a robot configuration file. @throws ConfigError listing every problem.
[[nodiscard]] RobotConfig load_robot_config(const std::string& path);

//! Parses YAML text; `source` names it in messages. @throws ConfigError.
[[nodiscard]] RobotConfig parse_robot_config(std::string_view yaml, const std::string& source);

}  // namespace ilcan::config
