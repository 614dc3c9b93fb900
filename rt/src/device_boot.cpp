#include "ilcan/rt/device_boot.hpp"

#include <algorithm>
#include <cmath>
#include <string>

namespace ilcan::rt {

namespace co = drivers::canopen;

std::uint16_t master_consumer_ms(const config::RobotConfig& cfg, const BootOptions& o) {
  const std::uint64_t ms = std::uint64_t{cfg.master.consumer_ms} * std::max(1U, o.time_scale);
  if (ms > 65535)
    throw config::ConfigError({cfg.source + ": master.consumer_ms " +
                               std::to_string(cfg.master.consumer_ms) + " x time scale " +
                               std::to_string(o.time_scale) + " = " + std::to_string(ms) +
                               " ms; the devices' 0x1016 takes at most 65535 ms"});
  return static_cast<std::uint16_t>(ms);
}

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
  // Slow motion (a guest under emulation, a node written in a script language) answers SDO
  // slower too: a late answer after a timed-out request would be taken for the retry's.
  b.sdo_timeout_ns = co::kSdoDefaultTimeoutNs * std::max(1U, o.time_scale);
  if (o.watch_master) {
    b.master_node = cfg.master.node;
    b.consumer_ms = master_consumer_ms(cfg, o);
    b.abort_connection = cfg.master.abort_connection;
    b.rpdo_timeout_ms = static_cast<std::uint16_t>(
        std::min<std::uint64_t>(65535, std::uint64_t{cfg.master.rpdo_timeout_ms} *
                                           std::max(1U, o.time_scale)));
  }
  b.quick_stop_option = jc.quick_stop.option;
  b.torque_slope = jc.quick_stop.torque_slope_permille_s;
  const double decel_counts =
      std::round(jc.quick_stop.deceleration_rad_s2 * jc.encoder_counts / (2.0 * 3.14159265358979323846));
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
  if (!(decel_counts >= 0 && decel_counts <= 4294967295.0))
    problems.push_back(where + "quick_stop.deceleration_rad_s2 gives " +
                       std::to_string(decel_counts) +
                       " counts/s^2; the drive's 0x6085 takes 0..4294967295");
  if (!problems.empty()) throw config::ConfigError(problems);
  b.quick_stop_deceleration = static_cast<std::uint32_t>(decel_counts);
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
    b.sdo_timeout_ns = co::kSdoDefaultTimeoutNs * std::max(1U, o.time_scale);  // as the drives'
    if (o.watch_master) {
      b.master_node = cfg.master.node;
      b.consumer_ms = master_consumer_ms(cfg, o);
    }
    try {
      co::boot_imu(runner, b);
    } catch (const std::exception& e) {
      throw std::runtime_error("IMU (node " + std::to_string(cfg.imu->node) + " on " +
                               cfg.imu->bus + "): " + e.what());
    }
  }
  // Everything booted: start each configured node, not all (a broadcast would start nodes on
  // the bus that are not ours, e.g. another controller's devices or a tool node).
  for (const auto& jc : cfg.joints) runner.send_nmt(iface(jc.bus), co::NmtCommand::kStart, jc.node);
  if (cfg.imu) runner.send_nmt(iface(cfg.imu->bus), co::NmtCommand::kStart, cfg.imu->node);
  return infos;
}

}  // namespace ilcan::rt
