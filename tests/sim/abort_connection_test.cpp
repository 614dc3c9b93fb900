// The emulated drive stops itself when it loses its master (CiA 301 heartbeat consumer and RPDO
// deadline, CiA 402 abort connection option 0x6007 and NMT leaving operational), and the
// objects the master's boot writes and reads back (0x1016, 0x6007, 0x1400:05, 0x605A, 0x6085,
// 0x6087). Timing is exact: the rig steps the drive at every bus event and every drive timer.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "drive_bench.hpp"

namespace ilcan::sim::test {
namespace {

using Frames = std::vector<std::string>;

constexpr const char* kEmcyHeartbeat = "083#3081110000000000";      //!< 0x8130, register 0x11
constexpr const char* kEmcyRpdoTimeout = "083#5082110000000000";    //!< 0x8250, register 0x11
constexpr const char* kEmcyCommunication = "083#0081110000000000";  //!< 0x8100, register 0x11

//! The SDO upload answer of a 2-byte object (index, sub 0) holding v.
std::string u16_answer(std::uint16_t index, std::uint16_t v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "583#4B%02X%02X00%02X%02X0000", index & 0xFFU,
                static_cast<unsigned>(index >> 8), v & 0xFFU, static_cast<unsigned>(v >> 8));
  return buf;
}

std::vector<Heard> only(const std::vector<Heard>& all, const std::string& prefix) {
  std::vector<Heard> out;
  for (const Heard& h : all)
    if (h.text.rfind(prefix, 0) == 0) out.push_back(h);
  return out;
}

//! What the master's boot does in pre-operational: write, then read back.
void boot_write(DriveBench& b, const std::string& write, const std::string& read,
                const std::string& expected) {
  std::string ok = "583#60" + write.substr(6, 6) + "00000000";
  EXPECT_EQ(b.rig.request(write), ok) << write;
  EXPECT_EQ(b.rig.request(read), expected) << read;
}

//! A master that runs: SYNC + RPDO1 (controlword, target torque 0) every 1 ms and its
//! heartbeat 701#05 every 10 ms, for n cycles; the drive ends in operation enabled.
struct CyclicMaster {
  DriveBench& b;
  std::int64_t last_heartbeat_ns = -1;  //!< when the last heartbeat was sent [ns]
  std::int64_t last_rpdo_ns = -1;       //!< when the last RPDO was sent [ns]
  bool heartbeat = true;                //!< sends its heartbeat
  int cycle = 0;
  void run(int n) {
    for (int i = 0; i < n; ++i, ++cycle) {
      const DriveState s = b.drive.state();
      const char* cw = s == DriveState::kSwitchOnDisabled  ? "203#06000000"
                       : s == DriveState::kReadyToSwitchOn ? "203#07000000"
                                                           : "203#0F000000";
      last_rpdo_ns = b.rig.net.now_ns();
      b.rig.send(cw);
      b.rig.send("080#");
      if (heartbeat && cycle % 10 == 0) {
        last_heartbeat_ns = b.rig.net.now_ns();
        b.rig.send("701#05");
      }
      b.rig.run_for(1 * kMs);
    }
  }
};

DriveBench& booted_cst(DriveBench& b) {
  b.rig.command({"603#2F6060000A000000"});
  return b;
}

void enable_sdo(DriveBench& b) {
  b.cw(0x06);
  b.cw(0x07);
  b.cw(0x0F);
  ASSERT_EQ(b.drive.state(), DriveState::kOperationEnabled);
}

// --- Heartbeat consumer ------------------------------------------------------------------------

TEST(DriveAbortConnection, MasterDiesWhileEnabledFaultsWithinTheConsumerTime) {
  DriveBench b;
  booted_cst(b);
  // The master's boot: 0x1016:01 = node 1, 100 ms; 0x6007 = 1 (fault); both read back.
  boot_write(b, "603#2316100164000100", "603#4016100100000000", "583#4316100164000100");
  boot_write(b, "603#2B07600001000000", "603#4007600000000000", u16_answer(0x6007, 1));
  b.start();
  CyclicMaster m{b};
  m.run(200);
  ASSERT_EQ(b.drive.state(), DriveState::kOperationEnabled);
  EXPECT_TRUE(only(b.rig.take_heard(), "083#").empty());
  // The master dies: no SYNC, no RPDO, no heartbeat. The heartbeat arrives within ~60 us.
  const std::int64_t hb = m.last_heartbeat_ns;
  b.rig.run_to(hb + 100 * kMs);
  EXPECT_EQ(b.drive.state(), DriveState::kOperationEnabled) << "not before the consumer time";
  b.rig.run_to(hb + 100 * kMs + 500 * kUs);
  const auto emcy = only(b.rig.take_heard(), "083#");
  ASSERT_EQ(emcy.size(), 1U);
  EXPECT_EQ(emcy[0].text, kEmcyHeartbeat);
  EXPECT_GT(emcy[0].t_ns, hb + 100 * kMs);
  EXPECT_EQ(b.drive.state(), DriveState::kFaultReactionActive);
  EXPECT_EQ(b.drive.torque_Nm(), 0.0);
  b.rig.run_to(hb + 101 * kMs + 500 * kUs);  // + fault_reaction_ns (1 ms)
  EXPECT_EQ(b.drive.state(), DriveState::kFault);
  EXPECT_EQ(b.rig.request("603#4041600000000000"), u16_answer(0x6041, 0x0218));
  EXPECT_EQ(b.rig.request("603#403F600000000000"), u16_answer(0x603F, 0x8130));
  b.rig.run_for(500 * kMs);
  EXPECT_TRUE(b.rig.take().empty()) << "one report per loss";
  EXPECT_EQ(b.drive.device().stats().heartbeats_lost, 1U);
}

TEST(DriveAbortConnection, HeartbeatLostWithoutPowerStageOnlySendsEmcy) {
  DriveBench b;
  b.rig.command({"603#2316100164000100"});  // node 1, 100 ms; 0x6007 = 1 (default)
  b.rig.send("701#05");
  b.rig.run_for(150 * kMs);
  EXPECT_EQ(b.rig.take(), Frames{kEmcyHeartbeat});
  EXPECT_EQ(b.drive.state(), DriveState::kSwitchOnDisabled) << "nothing to stop";
  EXPECT_EQ(b.drive.error_code(), 0);
  // The warning is active: 0x1001 equals the EMCY's register (CiA 301).
  EXPECT_EQ(b.rig.request("603#4001100000000000"), "583#4F01100011000000");
  // In fault too: the EMCY, no second fault.
  b.drive.inject_fault(0x2310);
  b.rig.run_for(5 * kMs);
  b.rig.take();
  b.rig.send("701#05");
  b.rig.run_for(150 * kMs);
  // The heartbeat came back (error reset, the over-current's 0x03 remains), then was lost
  // again: register the current error's 0x03 and the heartbeat's 0x11.
  EXPECT_EQ(b.rig.take(), (Frames{"083#0000030000000000", "083#3081130000000000"}));
  EXPECT_EQ(b.drive.state(), DriveState::kFault);
  EXPECT_EQ(b.drive.error_code(), 0x2310);
}

TEST(DriveAbortConnection, HeartbeatLostInReadyToSwitchOnFaults) {
  DriveBench b;
  b.rig.command({"603#2316100164000100"});
  b.cw(0x06);
  b.rig.send("701#05");
  b.rig.run_for(150 * kMs);
  EXPECT_EQ(b.rig.take(), Frames{kEmcyHeartbeat});
  EXPECT_EQ(b.drive.state(), DriveState::kFault) << "the power stage could be switched on";
  EXPECT_EQ(b.drive.error_code(), 0x8130);
}

DriveConfig spinning(double w0, std::int16_t qs_option) {
  DriveConfig c = node3();
  c.initial_mode = 10;
  c.quick_stop_option = qs_option;
  c.motor = {1e-4, 0.0, 0.0, w0};  // undamped: only the brake stops it
  return c;
}

TEST(DriveAbortConnection, Option3QuickStopsASpinningMotor) {
  DriveBench b(spinning(100.0, 2));
  b.rig.command({"603#2316100164000100", "603#2B07600003000000"});  // 0x6007 = 3
  enable_sdo(b);
  b.rig.send("701#05");
  b.rig.run_for(100 * kMs + 300 * kUs);
  EXPECT_EQ(b.rig.take(), Frames{kEmcyHeartbeat});
  EXPECT_EQ(b.drive.state(), DriveState::kQuickStopActive);
  EXPECT_DOUBLE_EQ(b.drive.torque_Nm(), -3.0) << "brakes with 0x6072 against the speed";
  for (int i = 0; i < 60; ++i) b.rig.run_for(100 * kUs);
  EXPECT_EQ(b.drive.state(), DriveState::kSwitchOnDisabled) << "0x605A = 2: then disabled";
  EXPECT_EQ(b.drive.last_transition(), 12);
  EXPECT_LT(std::abs(b.drive.motor().velocity_rad_s()), 3.1);
  EXPECT_EQ(b.drive.error_code(), 0);
}

TEST(DriveAbortConnection, Option2DisablesVoltageAndOption0OnlyReports) {
  DriveBench b(spinning(100.0, 2));
  b.rig.command({"603#2316100164000100", "603#2B07600002000000"});  // 0x6007 = 2
  enable_sdo(b);
  b.rig.send("701#05");
  b.rig.run_for(150 * kMs);
  EXPECT_EQ(b.rig.take(), Frames{kEmcyHeartbeat});
  EXPECT_EQ(b.drive.state(), DriveState::kSwitchOnDisabled);
  EXPECT_EQ(b.drive.last_transition(), 9);
  EXPECT_NEAR(b.drive.motor().velocity_rad_s(), 100.0, 1e-9) << "coasts";

  b.rig.command({"603#2B07600000000000"});  // 0x6007 = 0
  enable_sdo(b);
  b.rig.send("701#05");
  b.rig.run_for(150 * kMs);
  // The heartbeat back ends the first loss (error reset), the second loss is a new error.
  EXPECT_EQ(b.rig.take(), (Frames{"083#0000000000000000", kEmcyHeartbeat}));
  EXPECT_EQ(b.drive.state(), DriveState::kOperationEnabled);
}

TEST(DriveAbortConnection, DuplicateConsumerNodeIsRefused) {
  DriveConfig c = node3();
  c.consumer_heartbeats = 2;
  DriveBench b(c);
  EXPECT_EQ(b.rig.request("603#4016100000000000"), "583#4F16100002000000");
  EXPECT_EQ(b.rig.request("603#2316100164000100"), "583#6016100100000000");  // node 1, 100 ms
  EXPECT_EQ(b.rig.request("603#2316100232000100"), "583#8016100243000406");  // node 1 again
  EXPECT_EQ(b.rig.request("603#4016100200000000"), "583#4316100200000000") << "not stored";
  EXPECT_EQ(b.rig.request("603#2316100200000100"), "583#6016100200000000");  // time 0: off
  EXPECT_EQ(b.rig.request("603#2316100232000200"), "583#6016100200000000");  // node 2
  EXPECT_EQ(b.rig.request("603#2316100164000200"), "583#8016100143000406");  // sub 1 → node 2
  EXPECT_EQ(b.rig.request("603#2316100164000100"), "583#6016100100000000") << "rewrite itself";
  // The default drive has the one entry it always had.
  DriveBench one;
  EXPECT_EQ(one.rig.request("603#4016100000000000"), "583#4F16100001000000");
  EXPECT_EQ(one.rig.request("603#4016100100000000"), "583#4316100100000000");
}

// --- NMT leaving operational -------------------------------------------------------------------

TEST(DriveAbortConnection, NmtStopWhileEnabledFaultsSilently) {
  DriveBench b;
  booted_cst(b);
  b.start();
  enable_sdo(b);
  b.rig.send("000#0203");
  b.rig.run_for(5 * kMs);
  EXPECT_TRUE(b.rig.take().empty()) << "no EMCY in stopped";
  EXPECT_NE(b.drive.state(), DriveState::kOperationEnabled);
  EXPECT_EQ(b.drive.state(), DriveState::kFault);
  EXPECT_EQ(b.drive.error_code(), 0x8100);
  EXPECT_EQ(b.drive.torque_Nm(), 0.0);
  b.rig.command({"000#8003"});  // pre-operational: the master can read why
  EXPECT_EQ(b.rig.request("603#403F600000000000"), u16_answer(0x603F, 0x8100));
  EXPECT_EQ(b.rig.request("603#4001100000000000"), "583#4F01100011000000");
}

TEST(DriveAbortConnection, ForeignNmtStopAllTakesTheDriveOutOfOperationEnabled) {
  DriveBench b;
  booted_cst(b);
  b.start();
  CyclicMaster m{b};
  m.heartbeat = false;
  m.run(20);
  ASSERT_EQ(b.drive.state(), DriveState::kOperationEnabled);
  b.rig.take();
  b.rig.send("000#0200");  // someone else's NMT stop to all nodes
  m.run(5);                // the master goes on sending: stopped ignores its PDOs
  EXPECT_EQ(b.drive.nmt_state(), NmtState::kStopped);
  EXPECT_EQ(b.drive.state(), DriveState::kFault);
  EXPECT_TRUE(b.rig.take().empty()) << "stopped: no TPDO, no EMCY";
}

TEST(DriveAbortConnection, EnterPreOperationalWithOption3QuickStops) {
  DriveBench b(spinning(100.0, 6));
  b.rig.command({"603#2B07600003000000"});  // 0x6007 = 3
  b.start();
  enable_sdo(b);
  b.rig.send("000#8003");
  b.rig.run_for(300 * kUs);
  EXPECT_EQ(b.drive.state(), DriveState::kQuickStopActive);
  EXPECT_DOUBLE_EQ(b.drive.torque_Nm(), -3.0);
  for (int i = 0; i < 60; ++i) b.rig.run_for(100 * kUs);
  EXPECT_EQ(b.drive.state(), DriveState::kQuickStopActive) << "0x605A = 6 holds";
  EXPECT_EQ(b.drive.torque_Nm(), 0.0);
  EXPECT_TRUE(b.rig.take().empty()) << "no EMCY for a quick stop";
}

TEST(DriveAbortConnection, ResetCommunicationFromOperationalFaultsWithEmcy) {
  DriveBench b;
  booted_cst(b);
  b.start();
  enable_sdo(b);
  b.rig.send("000#8203");
  b.rig.run_for(2 * kMs);
  EXPECT_EQ(b.rig.take(), (Frames{"703#00", kEmcyCommunication}));
  EXPECT_EQ(b.drive.error_code(), 0x8100);
  b.rig.run_for(2 * kMs);
  EXPECT_EQ(b.drive.state(), DriveState::kFault);
}

TEST(DriveAbortConnection, ResetNodeResetsTheApplicationWithoutFault) {
  DriveBench b;
  booted_cst(b);
  b.start();
  enable_sdo(b);
  b.rig.send("000#8103");
  b.rig.run_for(2 * kMs);
  EXPECT_EQ(b.rig.take(), Frames{"703#00"});
  EXPECT_EQ(b.drive.state(), DriveState::kSwitchOnDisabled);
  EXPECT_EQ(b.drive.error_code(), 0);
}

TEST(DriveAbortConnection, NmtStopWithoutPowerStageDoesNothing) {
  DriveBench b;
  b.start();
  b.rig.command({"000#0203"});
  EXPECT_EQ(b.drive.state(), DriveState::kSwitchOnDisabled);
  EXPECT_EQ(b.drive.error_code(), 0);
  // Leaving pre-operational (never operational) is no loss of connection either.
  b.rig.command({"000#8003", "603#2F6060000A000000"});
  enable_sdo(b);
  b.rig.command({"000#0203"});
  EXPECT_EQ(b.drive.state(), DriveState::kOperationEnabled) << "pre-operational → stopped";
}

// --- RPDO deadline -----------------------------------------------------------------------------

TEST(DriveAbortConnection, RpdoDeadlineFaultsTheDrive) {
  DriveBench b;
  booted_cst(b);
  // 0x1400:05 = 5 ms (U16), read back; 0x1400:00 shows sub 5.
  boot_write(b, "603#2B00140505000000", "603#4000140500000000", "583#4B00140505000000");
  EXPECT_EQ(b.rig.request("603#4000140000000000"), "583#4F00140005000000");
  EXPECT_EQ(b.rig.request("603#4000140300000000"), "583#8000140311000906") << "no sub 3";
  b.start();
  CyclicMaster m{b};
  m.heartbeat = false;
  m.run(50);
  ASSERT_EQ(b.drive.state(), DriveState::kOperationEnabled);
  EXPECT_TRUE(only(b.rig.take_heard(), "083#").empty()) << "1 ms RPDOs meet a 5 ms deadline";
  const std::int64_t rpdo = m.last_rpdo_ns;  // arrives ~60 us later
  b.rig.run_to(rpdo + 5 * kMs);
  EXPECT_EQ(b.drive.state(), DriveState::kOperationEnabled);
  b.rig.run_to(rpdo + 5 * kMs + 500 * kUs);
  const auto emcy = only(b.rig.take_heard(), "083#");
  ASSERT_EQ(emcy.size(), 1U);
  EXPECT_EQ(emcy[0].text, kEmcyRpdoTimeout);
  EXPECT_GT(emcy[0].t_ns, rpdo + 5 * kMs);
  EXPECT_EQ(b.drive.error_code(), 0x8250);
  b.rig.run_for(2 * kMs);
  EXPECT_EQ(b.drive.state(), DriveState::kFault);
  b.rig.run_for(100 * kMs);
  EXPECT_TRUE(only(b.rig.take_heard(), "083#").empty()) << "once per expiry";
  EXPECT_EQ(b.drive.device().stats().rpdo_timeouts, 1U);
}

TEST(DriveAbortConnection, RpdoDeadlineOffByDefault) {
  DriveBench b;
  booted_cst(b);
  EXPECT_EQ(b.rig.request("603#4000140500000000"), "583#4B00140500000000");
  b.start();
  CyclicMaster m{b};
  m.heartbeat = false;
  m.run(20);
  ASSERT_EQ(b.drive.state(), DriveState::kOperationEnabled);
  b.rig.run_for(1000 * kMs);
  EXPECT_EQ(b.drive.state(), DriveState::kOperationEnabled) << "today's behaviour";
  EXPECT_EQ(b.drive.device().stats().rpdo_timeouts, 0U);
}

// --- Quick stop deceleration and torque slope --------------------------------------------------

TEST(DriveAbortConnection, BootObjectsReadBack) {
  DriveBench b;
  EXPECT_EQ(b.rig.request("603#4085600000000000"), "583#43856000FFFFFFFF") << "0x6085 default";
  EXPECT_EQ(b.rig.request("603#4087600000000000"), "583#4387600000000000") << "0x6087 default";
  boot_write(b, "603#2385600078563412", "603#4085600000000000", "583#4385600078563412");
  boot_write(b, "603#2387600040420F00", "603#4087600000000000", "583#4387600040420F00");
  boot_write(b, "603#2B5A600006000000", "603#405A600000000000", u16_answer(0x605A, 6));
  boot_write(b, "603#2B07600003000000", "603#4007600000000000", u16_answer(0x6007, 3));
  EXPECT_EQ(b.rig.request("603#2B07600004000000"), "583#8007600031000906") << "0x6007 0..3";
  EXPECT_EQ(b.rig.request("603#2B85600000000000"), "583#8085600013000706") << "U32: 4 bytes";
  // Reset node: the defaults again.
  b.rig.command({"000#8103"});
  EXPECT_EQ(b.rig.request("603#4085600000000000"), "583#43856000FFFFFFFF");
  EXPECT_EQ(b.rig.request("603#4087600000000000"), "583#4387600000000000");
  DriveConfig c = node3();
  c.torque_slope = 2500;
  c.quick_stop_deceleration = 1000000;
  DriveBench d(c);
  EXPECT_EQ(d.rig.request("603#4087600000000000"), "583#43876000C4090000");
  EXPECT_EQ(d.rig.request("603#4085600000000000"), "583#4385600040420F00");
}

//! A first-order motor that records every step it is given: end time [ns], torque [Nm], speed
//! after [rad/s].
class SpyMotor final : public MotorModel {
 public:
  struct Step {
    std::int64_t t_end_ns;
    double tau_Nm, w_rad_s;
  };
  explicit SpyMotor(const FirstOrderMotor::Params& p) : m_(p) {}
  std::vector<Step> steps;
  void apply_torque(double tau_Nm, double dt_s) noexcept override {
    m_.apply_torque(tau_Nm, dt_s);
    t_ns_ += std::llround(dt_s * 1e9);
    steps.push_back({t_ns_, tau_Nm, m_.velocity_rad_s()});
  }
  [[nodiscard]] double position_rad() const noexcept override { return m_.position_rad(); }
  [[nodiscard]] double velocity_rad_s() const noexcept override { return m_.velocity_rad_s(); }

 private:
  FirstOrderMotor m_;
  std::int64_t t_ns_ = 0;
};

TEST(DriveAbortConnection, TorqueSlopeRampsTheQuickStopBrake) {
  constexpr double kJ = 1e-4;  // [kg m^2], undamped
  SpyMotor motor({kJ, 0.0, 0.0, 100.0});
  DriveBench b(spinning(100.0, 2), &motor);
  // 0x6087 = 1 000 000 [0.1 %/s] = 1000 x rated per s = 1000 Nm/s (rated 1 Nm).
  b.rig.command({"603#2387600040420F00"});
  enable_sdo(b);
  b.rig.command({"603#2B716000C8000000"});  // 200 = 0.2 Nm
  b.rig.send("603#2B40600002000000");       // quick stop
  b.rig.run_for(500 * kUs);
  ASSERT_EQ(b.drive.state(), DriveState::kQuickStopActive);
  // t0: the end of the last step that still had the enabled torque.
  std::size_t k = motor.steps.size();
  while (k > 0 && std::abs(motor.steps[k - 1].tau_Nm - 0.2) > 1e-12) --k;
  ASSERT_GT(k, 0U);
  const std::int64_t t0 = motor.steps[k - 1].t_end_ns;
  const double w0 = motor.steps[k - 1].w_rad_s;
  ASSERT_GT(w0, 100.0);
  // τ(t) = 0.2 − 1000 t [Nm] down to −3 Nm (at t = 3.2 ms), against the positive speed.
  b.rig.run_to(t0 + 1 * kMs);
  EXPECT_NEAR(b.drive.torque_Nm(), -0.8, 1e-9);
  EXPECT_EQ(b.drive.od().get(b.drive.od().find(0x6077, 0)), -800) << "0x6077 shows the ramp";
  b.rig.run_to(t0 + 2 * kMs);
  // ω(2 ms) = ω0 + (0.2 t − 500 t²) / J: the ramp's impulse, whatever the step sizes.
  EXPECT_NEAR(motor.velocity_rad_s(), w0 + (0.2 * 2e-3 - 500.0 * 4e-6) / kJ, 1e-6);
  EXPECT_NEAR(b.drive.torque_Nm(), -1.8, 1e-9);
  b.rig.run_to(t0 + 4 * kMs);
  EXPECT_DOUBLE_EQ(b.drive.torque_Nm(), -3.0) << "the ramp ends at 0x6072";
  // Without the ramp 3 Nm stops ~100 rad/s in 3.4 ms; the ramp takes ~5.1 ms.
  const double w_full = w0 + (0.2 * 3.2e-3 - 500.0 * 3.2e-3 * 3.2e-3) / kJ;
  const double t_stop = 3.2e-3 + w_full * kJ / 3.0;
  ASSERT_GT(t_stop, 4.8e-3);
  b.rig.run_to(t0 + 4700 * kUs);
  EXPECT_EQ(b.drive.state(), DriveState::kQuickStopActive) << "still braking";
  EXPECT_NEAR(motor.velocity_rad_s(), w_full - 3.0 * (4.7e-3 - 3.2e-3) / kJ, 1e-6);
  for (int i = 0; i < 30; ++i) b.rig.run_for(100 * kUs);
  EXPECT_EQ(b.drive.state(), DriveState::kSwitchOnDisabled);
  EXPECT_LT(std::abs(motor.velocity_rad_s()), 3.1);
}

}  // namespace
}  // namespace ilcan::sim::test
