#include "ilcan/drivers/frame_directory.hpp"

#include <stdexcept>
#include <string>

namespace ilcan::drivers {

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
    case FrameRole::kMasterHeartbeat: return "MasterHeartbeat";
    case FrameRole::kDeviceOther: return "other";
    case FrameRole::kForeignNode: return "foreign node";
  }
  return "?";
}

namespace {

//! The role of function code fn (id & 0x780) of a configured device.
FrameRole device_role(std::uint32_t fn, bool imu) noexcept {
  switch (fn) {
    case 0x080: return FrameRole::kEmcy;
    case 0x180: return imu ? FrameRole::kImuAccel : FrameRole::kDriveTpdo1;
    case 0x280: return imu ? FrameRole::kImuGyro : FrameRole::kDriveTpdo2;
    case 0x200: return imu ? FrameRole::kDeviceOther : FrameRole::kDriveRpdo1;
    case 0x580: return FrameRole::kSdoResponse;
    case 0x600: return FrameRole::kSdoRequest;
    case 0x700: return FrameRole::kHeartbeat;
    default: return FrameRole::kDeviceOther;
  }
}

}  // namespace

FrameDirectory::FrameDirectory(std::size_t buses, std::span<const DeviceNode> devices,
                               std::uint8_t master_node) {
  if (buses > 32)
    throw std::invalid_argument("frame directory: at most 32 buses, got " + std::to_string(buses));
  std::array<std::uint8_t, 128> none{};
  none.fill(kNoDevice);
  std::vector<std::array<std::uint8_t, 128>> nodes(buses, none);
  std::array<std::uint8_t, 128> anywhere = none;
  for (const DeviceNode& d : devices) {
    if (d.bus >= buses || d.node == 0 || d.node > 127 || d.device == kNoDevice)
      throw std::invalid_argument("frame directory: device " + std::to_string(d.device) +
                                  " at node " + std::to_string(d.node) + " on bus " +
                                  std::to_string(d.bus) + ", expected node 1..127 on a bus < " +
                                  std::to_string(buses));
    nodes[d.bus][d.node] = d.device;
    anywhere[d.node] = d.device;
  }
  tables_.resize(buses);
  for (std::size_t b = 0; b < buses; ++b) {
    auto& t = tables_[b];
    t.fill(FrameKey{});
    t[0x000] = {FrameRole::kNmt, kNoDevice};
    t[0x080] = {FrameRole::kSync, kNoDevice};
    for (std::uint32_t id = 0x081; id < 0x780; ++id) {
      const std::uint32_t fn = id & 0x780U;
      const std::uint32_t n = id & 0x7FU;
      const bool node_range = fn == 0x080 || (fn >= 0x180 && fn <= 0x680) || fn == 0x700;
      if (n == 0 || !node_range) continue;
      const std::uint8_t dev = nodes[b][n];
      if (dev == kNoDevice) {
        t[id] = {FrameRole::kForeignNode, anywhere[n]};
        continue;
      }
      t[id] = {device_role(fn, dev == kImuDevice), dev};
    }
    if (master_node != 0 && master_node <= 127)
      t[0x700U + master_node] = {FrameRole::kMasterHeartbeat, kNoDevice};
  }
}

std::vector<std::size_t> buses_of_interfaces(std::span<const std::string> interfaces,
                                             std::span<const std::string> bus_names) {
  std::vector<std::size_t> bus_of(interfaces.size(), bus_names.size());
  for (std::size_t i = 0; i < interfaces.size(); ++i)
    for (std::size_t b = 0; b < bus_names.size(); ++b)
      if (interfaces[i] == bus_names[b]) bus_of[i] = b;
  return bus_of;
}

}  // namespace ilcan::drivers
