#include "cycle_plan.hpp"

namespace ilcan::app {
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
  for (const auto& j : cfg.joints) {
    const std::size_t b = cfg.bus_index(j.bus);
    plan[b].frames.push_back(pdo(0x200U + j.node, 4, fd(b)));  // RPDO1
    plan[b].frames.push_back(pdo(0x180U + j.node, 8, fd(b)));  // TPDO1
  }
  if (cfg.imu) {
    const std::size_t b = cfg.bus_index(cfg.imu->bus);
    plan[b].frames.push_back(pdo(0x180U + cfg.imu->node, 8, fd(b)));  // accelerometer
    plan[b].frames.push_back(pdo(0x280U + cfg.imu->node, 8, fd(b)));  // gyroscope
  }
  return plan;
}

}  // namespace ilcan::app
