// The one frame vocabulary: every role of the predefined connection set, per bus, and the
// frames it does not own (other buses' nodes, other COB-IDs of a device, the master).
#include <gtest/gtest.h>

#include <array>

#include "ilcan/drivers/frame_directory.hpp"

using namespace ilcan::drivers;

namespace {

// Two buses: joint 0 at node 1 and joint 1 at node 2 on bus 0, the IMU at node 20 on bus 1;
// the master is node 127.
FrameDirectory two_buses() {
  const std::array<DeviceNode, 3> d{{{0, 1, 0}, {0, 2, 1}, {1, 20, kImuDevice}}};
  return FrameDirectory(2, d, 127);
}

TEST(DriversFrameDirectory, ClassifiesThePredefinedConnectionSetPerBus) {
  const FrameDirectory d = two_buses();
  EXPECT_EQ(d.lookup(0, 0x000, false).role, FrameRole::kNmt);
  EXPECT_EQ(d.lookup(1, 0x080, false).role, FrameRole::kSync);
  EXPECT_EQ(d.lookup(0, 0x081, false).role, FrameRole::kEmcy);
  EXPECT_EQ(d.lookup(0, 0x182, false).role, FrameRole::kDriveTpdo1);
  EXPECT_EQ(d.lookup(0, 0x182, false).device, 1);
  EXPECT_EQ(d.lookup(0, 0x281, false).role, FrameRole::kDriveTpdo2);
  EXPECT_EQ(d.lookup(0, 0x201, false).role, FrameRole::kDriveRpdo1);
  EXPECT_EQ(d.lookup(0, 0x581, false).role, FrameRole::kSdoResponse);
  EXPECT_EQ(d.lookup(0, 0x601, false).role, FrameRole::kSdoRequest);
  EXPECT_EQ(d.lookup(0, 0x702, false).role, FrameRole::kHeartbeat);
  EXPECT_EQ(d.lookup(1, 0x194, false).role, FrameRole::kImuAccel);
  EXPECT_EQ(d.lookup(1, 0x294, false).role, FrameRole::kImuGyro);
  EXPECT_EQ(d.lookup(1, 0x294, false).device, kImuDevice);
  EXPECT_EQ(d.lookup(1, 0x77F, false).role, FrameRole::kMasterHeartbeat);
  EXPECT_EQ(d.lookup(0, 0x77F, false).role, FrameRole::kMasterHeartbeat);
}

TEST(DriversFrameDirectory, SaysWhatIsNotPartOfTheExchange) {
  const FrameDirectory d = two_buses();
  // Other COB-IDs of configured devices: TPDO3, RPDO2, the IMU's RPDO1.
  EXPECT_EQ(d.lookup(0, 0x381, false).role, FrameRole::kDeviceOther);
  EXPECT_EQ(d.lookup(0, 0x301, false).role, FrameRole::kDeviceOther);
  EXPECT_EQ(d.lookup(1, 0x214, false).role, FrameRole::kDeviceOther);
  EXPECT_EQ(d.lookup(1, 0x214, false).device, kImuDevice);
  // Node 1 is on bus 0: on bus 1 it is a foreign node that names the device on the other bus.
  EXPECT_EQ(d.lookup(1, 0x181, false).role, FrameRole::kForeignNode);
  EXPECT_EQ(d.lookup(1, 0x181, false).device, 0);
  // Node 5 is nowhere.
  EXPECT_EQ(d.lookup(0, 0x185, false).role, FrameRole::kForeignNode);
  EXPECT_EQ(d.lookup(0, 0x185, false).device, kNoDevice);
  // Not node-addressed (TIME, LSS, node 0 of a range), 29-bit, bad bus, bad id: unknown.
  EXPECT_EQ(d.lookup(0, 0x100, false).role, FrameRole::kUnknown);
  EXPECT_EQ(d.lookup(0, 0x7E5, false).role, FrameRole::kUnknown);
  EXPECT_EQ(d.lookup(0, 0x180, false).role, FrameRole::kUnknown);
  EXPECT_EQ(d.lookup(0, 0x181, true).role, FrameRole::kUnknown);
  EXPECT_EQ(d.lookup(2, 0x181, false).role, FrameRole::kUnknown);
  EXPECT_EQ(d.lookup(0, 0x800, false).role, FrameRole::kUnknown);
  static_assert(noexcept(d.lookup(0, 0, false)));
}

TEST(DriversFrameDirectory, RefusesWhatCannotBeABus) {
  const std::array<DeviceNode, 1> bad_bus{{{2, 1, 0}}};
  EXPECT_THROW(FrameDirectory(2, bad_bus), std::invalid_argument);
  const std::array<DeviceNode, 1> node0{{{0, 0, 0}}};
  EXPECT_THROW(FrameDirectory(1, node0), std::invalid_argument);
  EXPECT_THROW(FrameDirectory(33, {}), std::invalid_argument);
}

}  // namespace
