// IMU node emulator (node 0x20): boot, SDO identity and scales, TPDO1/TPDO2 after SYNC with exact
// bytes, scaling and saturation, the shared sample counter, skipped samples and stop.
#include "ilcan/sim/imu_node.hpp"

#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <stdexcept>
#include <string>
#include <vector>

#include "sim_rig.hpp"

namespace ilcan::sim::test {
namespace {

using Frames = std::vector<std::string>;

struct ImuBench {
  Rig rig;
  ConstantImuSource source;
  ImuNode imu;
  explicit ImuBench(ImuConfig c = {}) : imu(rig.port(), c, &source) {
    rig.add(imu);
    rig.run_to(1 * kMs);
  }
  Frames sync() {
    rig.send("080#");
    rig.run_for(1 * kMs);
    return rig.take();
  }
};

std::string real_read(std::uint8_t sub, float v) {
  const auto u = std::bit_cast<std::uint32_t>(v);
  char buf[64];
  std::snprintf(buf, sizeof buf, "5A0#430321%02X%02X%02X%02X%02X", static_cast<unsigned>(sub),
                u & 0xFFU, (u >> 8) & 0xFFU, (u >> 16) & 0xFFU, u >> 24);
  return buf;
}

TEST(ImuNode, BootsAndAnswersIdentityAndScales) {
  ImuBench b;
  EXPECT_EQ(b.rig.take(), Frames{"720#00"});
  EXPECT_EQ(b.imu.nmt_state(), NmtState::kPreOperational);
  EXPECT_EQ(b.rig.request("620#4018100200000000"), "5A0#4318100294040000");  // product code
  EXPECT_EQ(b.rig.request("620#4003210100000000"), real_read(1, 3.33F));
  EXPECT_EQ(b.rig.request("620#4003210200000000"), "5A0#43032102CDCC4C3D");  // 0.05F
  EXPECT_EQ(b.rig.request("620#4000100000000000"), "5A0#4300100000000000");  // device type
  EXPECT_EQ(b.rig.request("620#4000210300000000"), "5A0#4B00210300000000");  // accel z, no sample
  EXPECT_EQ(b.rig.request("620#2B00210300000000"), "5A0#8000210302000106");  // read-only
}

TEST(ImuNode, TpdosAfterEachSyncWithTheSameCounter) {
  ImuBench b;
  b.rig.take();
  EXPECT_TRUE(b.sync().empty()) << "pre-operational";
  b.rig.command({"000#0120"});
  // At rest, z up: 9.80665 m/s^2 / 3.33 mg = 300.3 → 300 = 0x012C.
  EXPECT_EQ(b.sync(), (Frames{"1A0#000000002C010000", "2A0#0000000000000000"}));
  EXPECT_EQ(b.sync(), (Frames{"1A0#000000002C010100", "2A0#0000000000000100"}));
  b.source.set({1.0, -2.0, 9.80665}, {0.1, -0.2, 10.0});
  // accel 30.6 → 31, -61.2 → -61, 300; gyro 5.73 deg/s → 115, -229, 572.96 deg/s → 11459.
  EXPECT_EQ(b.sync(), (Frames{"1A0#1F00C3FF2C010200", "2A0#73001BFFC32C0200"}));
  b.source.set({2000.0, -2000.0, 0.0}, {100.0, -100.0, 0.0});  // saturate
  EXPECT_EQ(b.sync(), (Frames{"1A0#FF7F008000000300", "2A0#FF7F008000000300"}));
  EXPECT_EQ(b.imu.counter(), 4);
}

TEST(ImuNode, SkippedSamplesLeaveAGap) {
  ImuBench b;
  b.rig.command({"000#0120"});
  EXPECT_EQ(b.sync().size(), 2U);  // counter 0
  b.imu.skip_samples(2);
  EXPECT_TRUE(b.sync().empty());  // 1
  EXPECT_TRUE(b.sync().empty());  // 2
  EXPECT_EQ(b.sync(), (Frames{"1A0#000000002C010300", "2A0#0000000000000300"}));
}

TEST(ImuNode, StopFreezesTheCounter) {
  ImuBench b;
  b.rig.command({"000#0120"});
  EXPECT_EQ(b.sync().size(), 2U);  // counter 0
  b.imu.set_stopped(true);
  for (int i = 0; i < 5; ++i) EXPECT_TRUE(b.sync().empty());
  b.imu.set_stopped(false);
  EXPECT_EQ(b.sync(), (Frames{"1A0#000000002C010100", "2A0#0000000000000100"}));
  b.imu.comm_faults().mute = true;
  EXPECT_TRUE(b.sync().empty());
  EXPECT_TRUE(b.rig.request("620#4018100200000000").starts_with("<0"));
}

TEST(ImuNode, CounterRestartsOnResetAndTpdosCanBeRemapped) {
  ImuConfig c;
  c.heartbeat_ms = 100;
  ImuBench b(c);
  b.rig.command({"000#0120"});
  b.sync();
  b.sync();
  b.rig.send("000#8120");
  b.rig.run_for(1 * kMs);
  EXPECT_EQ(b.rig.take(), Frames{"720#00"});
  // TPDO2 off; TPDO1 = counter + accel x.
  for (const char* f : {"620#23011801A0020080", "620#23001801A0010080", "620#2F001A0000000000",
                        "620#23001A0110000221", "620#23001A0210010021", "620#2F001A0002000000",
                        "620#23001801A0010000"}) {
    EXPECT_EQ(b.rig.request(f).substr(0, 6), "5A0#60") << f;
  }
  b.rig.command({"000#0120"});
  b.source.set({1.0, 0.0, 0.0}, {0.0, 0.0, 0.0});
  EXPECT_EQ(b.sync(), Frames{"1A0#00001F00"});
  EXPECT_EQ(b.sync(), Frames{"1A0#01001F00"});
}

TEST(ImuNode, HeartbeatAndScaleConversions) {
  ImuConfig c;
  c.heartbeat_ms = 100;
  c.accel_scale_mg = 1.0;
  c.gyro_scale_dps = 1.0;
  ImuBench b(c);
  b.rig.take();
  b.rig.run_for(300 * kMs);
  EXPECT_EQ(b.rig.take(), (Frames{"720#7F", "720#7F", "720#7F"}));
  EXPECT_EQ(b.imu.accel_lsb(kStandardGravity), 1000);
  EXPECT_EQ(b.imu.accel_lsb(-kStandardGravity * 40), -32768);
  EXPECT_EQ(b.imu.gyro_lsb(std::numbers::pi), 180);
  EXPECT_EQ(b.imu.gyro_lsb(std::nan("")), 0);
  c.gyro_scale_dps = 0.0;
  EXPECT_THROW(ImuNode(b.rig.port(), c), std::invalid_argument);
}

}  // namespace
}  // namespace ilcan::sim::test
