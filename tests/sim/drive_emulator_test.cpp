// Drive emulator physics and configuration: torque law and clamping, zero-order hold between
// events, encoder conversion and wrap, a pluggable motor, configure-time errors.
#include "ilcan/sim/drive_emulator.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>
#include <vector>

#include "drive_bench.hpp"

namespace ilcan::sim::test {
namespace {

//! A motor that records what it was asked to do.
class RecordingMotor final : public MotorModel {
 public:
  struct Call {
    double tau, dt;
  };
  std::vector<Call> calls;
  double q = 0.0, w = 0.0;
  void apply_torque(double tau_Nm, double dt_s) noexcept override {
    calls.push_back({tau_Nm, dt_s});
  }
  [[nodiscard]] double position_rad() const noexcept override { return q; }
  [[nodiscard]] double velocity_rad_s() const noexcept override { return w; }
};

DriveConfig cst(std::uint32_t rated_mNm) {
  DriveConfig c = node3();
  c.initial_mode = 10;
  c.rated_torque_mNm = rated_mNm;
  return c;
}

void enable(DriveBench& b) {
  b.cw(0x06);
  b.cw(0x07);
  b.cw(0x0F);
  ASSERT_EQ(b.drive.state(), DriveState::kOperationEnabled);
}

std::string sw(std::uint16_t v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "583#4B416000%02X%02X0000", v & 0xFFU,
                static_cast<unsigned>(v >> 8));
  return buf;
}

TEST(DriveEmulator, TorqueLawAndClamp) {
  RecordingMotor m;
  DriveBench b(cst(2000), &m);
  enable(b);
  EXPECT_EQ(b.rig.request("603#2B716000F4010000"), "583#6071600000000000");  // 500 = 50 %
  EXPECT_DOUBLE_EQ(b.drive.torque_Nm(), 1.0);
  EXPECT_EQ(b.rig.request("603#4077600000000000"), "583#4B776000F4010000");
  EXPECT_EQ(b.rig.request("603#2B716000A00F0000"), "583#6071600000000000");  // 4000 > 3000
  EXPECT_DOUBLE_EQ(b.drive.torque_Nm(), 6.0);
  EXPECT_EQ(b.rig.request("603#4041600000000000"), sw(0x1A37)) << "internal limit active";
  EXPECT_EQ(b.rig.request("603#2B71600060F00000"), "583#6071600000000000");  // -4000
  EXPECT_DOUBLE_EQ(b.drive.torque_Nm(), -6.0);
  EXPECT_EQ(b.rig.request("603#4077600000000000"), "583#4B77600048F40000");  // -3000
  EXPECT_EQ(b.rig.request("603#2B726000E8030000"), "583#6072600000000000");  // max 100 %
  EXPECT_DOUBLE_EQ(b.drive.torque_Nm(), -2.0);
  b.cw(0x07);  // disable operation: no torque
  EXPECT_EQ(b.drive.torque_Nm(), 0.0);
}

TEST(DriveEmulator, NoTorqueWithoutCst) {
  RecordingMotor m;
  DriveBench b(node3(), &m);  // mode 0
  enable(b);
  b.rig.command({"603#2B716000F4010000"});
  EXPECT_EQ(b.drive.torque_Nm(), 0.0);
  EXPECT_EQ(b.rig.request("603#4041600000000000"), sw(0x0237));
}

TEST(DriveEmulator, TorqueIsHeldBetweenEventsAndTimeAddsUp) {
  RecordingMotor m;
  DriveBench b(cst(1000), &m);
  enable(b);
  m.calls.clear();
  const std::int64_t t0 = b.rig.net.now_ns();
  b.rig.send("603#2B716000C8000000");  // 200 = 0.2 Nm, arrives ~130 us later
  b.rig.run_for(10 * kMs);
  b.rig.run_for(10 * kMs);
  double total = 0.0, before = 0.0, after = 0.0;
  for (const auto& c : m.calls) {
    total += c.dt;
    (c.tau == 0.0 ? before : after) += c.dt;
    EXPECT_TRUE(c.tau == 0.0 || c.tau == 0.2) << c.tau;
  }
  EXPECT_NEAR(total, static_cast<double>(b.rig.net.now_ns() - t0) * 1e-9, 1e-12);
  EXPECT_GT(before, 100e-6);
  EXPECT_LT(before, 200e-6) << "zero until the SDO write arrived";
  EXPECT_NEAR(after, 0.02 - before, 1e-12);
}

TEST(DriveEmulator, EncoderCountsAndWrap) {
  RecordingMotor m;
  DriveConfig c = node3();
  c.counts_per_rev = 4096;
  DriveBench b(c, &m);
  m.q = 2.0 * std::numbers::pi * 1.5;  // 1.5 rev
  m.w = -2.0 * std::numbers::pi * 10;  // -10 rev/s
  b.rig.run_for(1 * kMs);
  EXPECT_EQ(b.drive.position_counts(), 6144);
  EXPECT_EQ(b.rig.request("603#406C600000000000"), "583#436C60000060FFFF");  // -40960
  m.q = 2.0 * std::numbers::pi * (1048576.0 + 0.25);  // 2^20 rev = 2^32 counts: wraps to 1024
  b.rig.run_for(1 * kMs);
  EXPECT_EQ(b.drive.position_counts(), 1024);
  m.q = -2.0 * std::numbers::pi * 0.25;
  b.rig.run_for(1 * kMs);
  EXPECT_EQ(b.drive.position_counts(), -1024);
  EXPECT_EQ(b.rig.request("603#408F600100000000"), "583#438F600100100000");  // 4096
}

TEST(DriveEmulator, BuiltInMotorFollowsItsModel) {
  DriveConfig c = cst(1000);
  c.motor = {1e-4, 1e-3, 0.0, 0.0};
  DriveBench b(c);
  enable(b);
  b.rig.command({"603#2B71600064000000"});  // 0.1 Nm from the write's arrival
  FirstOrderMotor ref(
      {1e-4, 1e-3, b.drive.motor().position_rad(), b.drive.motor().velocity_rad_s()});
  b.rig.run_for(100 * kMs);
  ref.apply_torque(0.1, 0.1);
  EXPECT_NEAR(b.drive.motor().velocity_rad_s(), ref.velocity_rad_s(), 1e-9);
  EXPECT_NEAR(b.drive.motor().position_rad(), ref.position_rad(), 1e-9);
  EXPECT_EQ(b.drive.position_counts(),
            std::llround(ref.position_rad() / (2.0 * std::numbers::pi) * 131072.0));
}

TEST(DriveEmulator, ConfigurationErrorsSayWhatWasExpected) {
  drivers::SimNetwork net;
  const std::size_t bus = net.add_bus({"sim0", {1'000'000, 0}, 0.0, 0.0});
  drivers::SimPortConfig pc;
  pc.buses = {bus};
  drivers::SimPort& port = net.attach(pc);
  const auto message = [&](DriveConfig c) -> std::string {
    try {
      DriveEmulator d(port, c);
      return "no error";
    } catch (const std::invalid_argument& e) {
      return e.what();
    }
  };
  DriveConfig c = node3();
  c.node_id = 0;
  EXPECT_NE(message(c).find("expected a node id in 1..127, found 0"), std::string::npos)
      << message(c);
  c = node3();
  c.node_id = 128;
  EXPECT_NE(message(c).find("found 128"), std::string::npos);
  c = node3();
  c.iface = 1;
  EXPECT_NE(message(c).find("interface"), std::string::npos);
  c = node3();
  c.counts_per_rev = 0;
  EXPECT_NE(message(c).find("counts_per_rev > 0"), std::string::npos);
  c = node3();
  c.quick_stop_option = 9;
  EXPECT_NE(message(c).find("quick_stop_option 0..8, found 9"), std::string::npos);
  c = node3();
  c.initial_mode = 8;
  EXPECT_NE(message(c).find("initial_mode 0 or 10, found 8"), std::string::npos);
  c = node3();
  c.motor.inertia_kg_m2 = 0.0;
  EXPECT_NE(message(c).find("inertia"), std::string::npos);
  c = node3();
  c.sdo_timeout_ns = 0;
  EXPECT_NE(message(c).find("SDO timeout"), std::string::npos);
  EXPECT_EQ(message(node3()), "no error");
}

}  // namespace
}  // namespace ilcan::sim::test
