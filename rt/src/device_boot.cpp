#include "ilcan/rt/device_boot.hpp"

#include <cmath>
#include <string>

namespace ilcan::rt {

namespace co = drivers::canopen;

co::DriveBootConfig drive_boot_config(const config::RobotConfig& cfg, std::size_t j,
                                      std::size_t iface, const BootOptions& o) {
  const config::JointConfig& jc = cfg.joints.at(j);
  co::DriveBootConfig b;
  b.iface = iface;
  b.node = jc.node;
  b.reset = o.reset;
  b.heartbeat_ms = o.heartbeat_ms;
  b.velocity_tpdo = o.velocity_tpdo;
  b.interpolation_period_us = cfg.control_period_us;
  const double permille = std::round(1000.0 * jc.limits.torque_Nm / jc.rated_torque_Nm);
  const double counts =
      std::round(jc.limits.following_error_rad * jc.encoder_counts / (2.0 * 3.14159265358979323846));
  std::vector<std::string> problems;
  const std::string where = cfg.source + ":" + std::to_string(jc.line) + ": joints[" +
                            std::to_string(j) + "] '" + jc.name + "': ";
  if (!(permille >= 1 && permille <= 65535))
    problems.push_back(where + "torque limit " + std::to_string(jc.limits.torque_Nm) +
                       " Nm is " + std::to_string(permille) +
                       " per mille of the rated torque; the drive's 0x6072 takes 1..65535");
  if (!(counts >= 1 && counts < 4294967295.0))
    problems.push_back(where + "following-error limit gives " + std::to_string(counts) +
                       " counts; the drive's 0x6065 takes 1..4294967294");
  if (!problems.empty()) throw config::ConfigError(problems);
  b.max_torque_permille = static_cast<std::uint16_t>(permille);
  b.following_error_window = static_cast<std::uint32_t>(counts);
  return b;
}

std::vector<co::DriveBootInfo> boot_devices(co::SdoRunner& runner, const config::RobotConfig& cfg,
                                            const std::vector<std::size_t>& bus_iface,
                                            const BootOptions& o) {
  auto iface = [&](const std::string& bus) {
    const std::size_t b = cfg.bus_index(bus);
    return bus_iface.empty() ? b : bus_iface.at(b);
  };
  std::vector<co::DriveBootInfo> infos;
  for (std::size_t j = 0; j < cfg.joints.size(); ++j) {
    const auto& jc = cfg.joints[j];
    const co::DriveBootConfig b = drive_boot_config(cfg, j, iface(jc.bus), o);
    try {
      infos.push_back(co::boot_drive(runner, b));
    } catch (const std::exception& e) {
      throw std::runtime_error("joint " + jc.name + " (node " + std::to_string(jc.node) + " on " +
                               jc.bus + "): " + e.what());
    }
  }
  if (cfg.imu) {
    co::ImuBootConfig b;
    b.iface = iface(cfg.imu->bus);
    b.node = cfg.imu->node;
    b.reset = o.reset;
    b.heartbeat_ms = o.heartbeat_ms;
    try {
      co::boot_imu(runner, b);
    } catch (const std::exception& e) {
      throw std::runtime_error("IMU (node " + std::to_string(cfg.imu->node) + " on " +
                               cfg.imu->bus + "): " + e.what());
    }
  }
  // Everything booted: start all nodes on every bus.
  for (std::size_t b = 0; b < cfg.buses.size(); ++b)
    runner.send_nmt(bus_iface.empty() ? b : bus_iface.at(b), co::NmtCommand::kStart, 0);
  return infos;
}

}  // namespace ilcan::rt
