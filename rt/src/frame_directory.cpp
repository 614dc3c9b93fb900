#include "ilcan/rt/frame_directory.hpp"

#include <string_view>
#include <vector>

namespace ilcan::rt {

FrameDirectory make_frame_directory(const config::RobotConfig& cfg) {
  // A loaded configuration has every device on a configured bus with a node id 1..127
  // (config validates it); a hand-built one that does not simply leaves the device out.
  std::vector<drivers::DeviceNode> devices;
  auto add = [&](std::string_view bus, std::uint8_t node, std::uint8_t device) {
    const std::size_t b = cfg.bus_index(bus);
    const auto n = static_cast<std::uint8_t>(node & 0x7FU);
    if (b < cfg.buses.size() && n != 0) devices.push_back({b, n, device});
  };
  for (std::size_t j = 0; j < cfg.joints.size() && j < kImuDevice; ++j)
    add(cfg.joints[j].bus, cfg.joints[j].node, static_cast<std::uint8_t>(j));
  if (cfg.imu) add(cfg.imu->bus, cfg.imu->node, kImuDevice);
  return FrameDirectory(cfg.buses.size(), devices, cfg.master.node);
}

}  // namespace ilcan::rt
