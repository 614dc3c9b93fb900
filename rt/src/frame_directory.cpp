#include "ilcan/rt/frame_directory.hpp"

#include <stdexcept>
#include <string>

namespace ilcan::rt {

std::string_view to_string(FrameRole r) noexcept {
  switch (r) {
    case FrameRole::kUnknown: return "unknown";
    case FrameRole::kNmt: return "NMT";
    case FrameRole::kSync: return "SYNC";
    case FrameRole::kEmcy: return "EMCY";
    case FrameRole::kDriveTpdo1: return "TPDO1";
    case FrameRole::kDriveTpdo2: return "TPDO2";
    case FrameRole::kDriveRpdo1: return "RPDO1";
    case FrameRole::kImuAccel: return "IMU_Accel";
    case FrameRole::kImuGyro: return "IMU_Gyro";
    case FrameRole::kSdoResponse: return "SDO_Tx";
    case FrameRole::kSdoRequest: return "SDO_Rx";
    case FrameRole::kHeartbeat: return "Heartbeat";
  }
  return "?";
}

FrameDirectory::FrameDirectory(const config::RobotConfig& cfg) {
  if (cfg.buses.size() > 32)
    throw std::invalid_argument("frame directory: at most 32 buses, got " +
                                std::to_string(cfg.buses.size()));
  std::array<std::uint8_t, 128> none{};
  none.fill(kNoDevice);
  nodes_.assign(cfg.buses.size(), none);
  for (std::size_t j = 0; j < cfg.joints.size() && j < kImuDevice; ++j) {
    const std::size_t b = cfg.bus_index(cfg.joints[j].bus);
    if (b < nodes_.size()) nodes_[b][cfg.joints[j].node & 0x7F] = static_cast<std::uint8_t>(j);
  }
  if (cfg.imu) {
    const std::size_t b = cfg.bus_index(cfg.imu->bus);
    if (b < nodes_.size()) nodes_[b][cfg.imu->node & 0x7F] = kImuDevice;
  }
}

FrameKey FrameDirectory::lookup(std::size_t bus, std::uint32_t id, bool extended) const noexcept {
  if (extended || bus >= nodes_.size() || id > 0x7FF) return {};
  if (id == 0x000) return {FrameRole::kNmt, kNoDevice};
  if (id == 0x080) return {FrameRole::kSync, kNoDevice};
  const std::uint8_t node = static_cast<std::uint8_t>(id & 0x7F);
  const std::uint8_t dev = nodes_[bus][node];
  if (node == 0 || dev == kNoDevice) return {};
  const bool imu = dev == kImuDevice;
  switch (id & 0x780) {
    case 0x080: return {FrameRole::kEmcy, dev};
    case 0x180: return {imu ? FrameRole::kImuAccel : FrameRole::kDriveTpdo1, dev};
    case 0x280: return {imu ? FrameRole::kImuGyro : FrameRole::kDriveTpdo2, dev};
    case 0x200: return imu ? FrameKey{} : FrameKey{FrameRole::kDriveRpdo1, dev};
    case 0x580: return {FrameRole::kSdoResponse, dev};
    case 0x600: return {FrameRole::kSdoRequest, dev};
    case 0x700: return {FrameRole::kHeartbeat, dev};
    default: return {};
  }
}

}  // namespace ilcan::rt
