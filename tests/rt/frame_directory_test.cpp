// The frame directory of the default configuration: every device at its configured bus and node.
#include <gtest/gtest.h>

#include "ilcan/config/robot_config.hpp"
#include "ilcan/rt/frame_directory.hpp"

using namespace ilcan;
using rt::FrameRole;

namespace {

TEST(FrameDirectory, ResolvesTheDefaultConfiguration) {
  const auto cfg = config::load_robot_config(std::string(ILCAN_SOURCE_DIR) + "/config/default.yaml");
  const rt::FrameDirectory d = rt::make_frame_directory(cfg);
  EXPECT_EQ(d.lookup(0, 0x080, false).role, FrameRole::kSync);
  EXPECT_EQ(d.lookup(2, 0x000, false).role, FrameRole::kNmt);
  const auto k = d.lookup(0, 0x183, false);
  EXPECT_EQ(k.role, FrameRole::kDriveTpdo1);
  EXPECT_EQ(k.device, 2);  // j3
  EXPECT_EQ(d.lookup(1, 0x204, false).role, FrameRole::kDriveRpdo1);
  EXPECT_EQ(d.lookup(1, 0x204, false).device, 3);
  EXPECT_EQ(d.lookup(1, 0x286, false).role, FrameRole::kDriveTpdo2);
  EXPECT_EQ(d.lookup(2, 0x194, false).role, FrameRole::kImuAccel);
  EXPECT_EQ(d.lookup(2, 0x294, false).role, FrameRole::kImuGyro);
  EXPECT_EQ(d.lookup(2, 0x194, false).device, rt::kImuDevice);
  EXPECT_EQ(d.lookup(0, 0x701, false).role, FrameRole::kHeartbeat);
  EXPECT_EQ(d.lookup(0, 0x581, false).role, FrameRole::kSdoResponse);
  EXPECT_EQ(d.lookup(0, 0x601, false).role, FrameRole::kSdoRequest);
  EXPECT_EQ(d.lookup(0, 0x081, false).role, FrameRole::kEmcy);
  // Node 4 lives on can1, not can0; the IMU has no RPDO; extended ids and bad buses are unknown.
  EXPECT_EQ(d.lookup(0, 0x184, false).role, FrameRole::kForeignNode);
  EXPECT_EQ(d.lookup(0, 0x184, false).device, 3);
  EXPECT_EQ(d.lookup(2, 0x214, false).role, FrameRole::kDeviceOther);
  EXPECT_EQ(d.lookup(0, 0x77F, false).role, FrameRole::kMasterHeartbeat);
  EXPECT_EQ(d.lookup(0, 0x181, true).role, FrameRole::kUnknown);
  EXPECT_EQ(d.lookup(3, 0x181, false).role, FrameRole::kUnknown);
  EXPECT_EQ(d.lookup(0, 0x381, false).role, FrameRole::kDeviceOther);
  static_assert(noexcept(d.lookup(0, 0, false)));
}

}  // namespace
