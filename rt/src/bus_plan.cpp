#include "ilcan/rt/bus_plan.hpp"

#include <cstdio>
#include <stdexcept>
#include <string>

namespace ilcan::rt {
namespace {
drivers::CanFrame pdo(std::uint32_t cob_id, std::uint8_t len, bool fd) {
  drivers::CanFrame f;
  f.id = cob_id;
  f.len = len;
  if (fd) {
    f.flags = drivers::kFd;
    f.fd_flags = drivers::kBrs;
  }
  return f;
}
}  // namespace

std::vector<BusPlan> cycle_plan(const config::RobotConfig& cfg) {
  std::vector<BusPlan> plan(cfg.buses.size());
  for (std::size_t b = 0; b < cfg.buses.size(); ++b) {
    plan[b].timing = {cfg.buses[b].bitrate, cfg.buses[b].fd_data_bitrate};
    plan[b].frames.push_back(pdo(0x080, 0, false));  // SYNC: classic, no counter
  }
  const auto fd = [&](std::size_t b) { return cfg.buses[b].fd_data_bitrate != 0; };
  const auto bus_of = [&](const std::string& who, const std::string& bus) {
    const std::size_t b = cfg.bus_index(bus);
    if (b >= plan.size())  // a configuration the loader let through must not index past plan
      throw std::invalid_argument(cfg.source + ": " + who + " is on bus '" + bus +
                                  "', which the configuration does not have");
    return b;
  };
  for (const auto& j : cfg.joints) {
    const std::size_t b = bus_of("joint " + j.name, j.bus);
    plan[b].frames.push_back(pdo(0x200U + j.node, 4, fd(b)));  // RPDO1
    plan[b].frames.push_back(pdo(0x180U + j.node, 8, fd(b)));  // TPDO1
  }
  if (cfg.imu) {
    const std::size_t b = bus_of("the IMU", cfg.imu->bus);
    plan[b].frames.push_back(pdo(0x180U + cfg.imu->node, 8, fd(b)));  // accelerometer
    plan[b].frames.push_back(pdo(0x280U + cfg.imu->node, 8, fd(b)));  // gyroscope
  }
  // The master's heartbeat (1 byte, classic) on every bus: not in every cycle, but a worst-case
  // cycle has it (ilcan-rt sends it with the SYNC every master.heartbeat_ms).
  if (cfg.master.heartbeat_ms > 0)
    for (auto& p : plan) p.frames.push_back(pdo(0x700U + cfg.master.node, 1, false));
  const std::int64_t period_ns = static_cast<std::int64_t>(cfg.control_period_us) * 1000;
  for (auto& p : plan) p.load = drivers::cycle_load(p.frames, p.timing, period_ns);
  return plan;
}

void check_bus_budget(const config::RobotConfig& cfg) {
  const auto plan = cycle_plan(cfg);
  std::vector<std::string> problems;
  for (std::size_t b = 0; b < plan.size(); ++b) {
    const auto& bus = cfg.buses[b];
    if (plan[b].load.fraction <= bus.load_limit) continue;
    char text[256];
    std::snprintf(text, sizeof text,
                  "%s:%d: buses[%zu] '%s': one %u us cycle needs %.1f us of the bus (%.1f %%), over "
                  "its load limit of %.0f %% (move drives to another bus, use CAN FD, or lengthen "
                  "control_period_us)",
                  cfg.source.c_str(), bus.line, b, bus.name.c_str(), cfg.control_period_us,
                  plan[b].load.busy_ns / 1000.0, 100.0 * plan[b].load.fraction,
                  100.0 * bus.load_limit);
    problems.emplace_back(text);
  }
  if (!problems.empty()) throw config::ConfigError(problems);
}

}  // namespace ilcan::rt
