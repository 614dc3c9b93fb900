// CiA 402 device state machine: every transition and every ignored command (table), the
// controlword decoding against the CiA 402 masks, and the drive emulator's statuswords, quick
// stop options, faults with EMCY, the fault reset edge and the fault hooks over the bus.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "drive_bench.hpp"
#include "ilcan/sim/cia402_state_machine.hpp"
#include "test_options.hpp"

namespace ilcan::sim::test {
namespace {

using S = DriveState;
using Frames = std::vector<std::string>;

// --- Pure state machine ---------------------------------------------------------------------

struct Row {
  S from;
  std::uint16_t cw;
  S to;
  int transition;
};

// Every state × {disable voltage, quick stop, shutdown, switch on, enable operation, fault
// reset}: CiA 402-2 device control table; rows with transition 0 are ignored commands.
const std::vector<Row> kTable = {
    {S::kSwitchOnDisabled, 0x00, S::kSwitchOnDisabled, 0},
    {S::kSwitchOnDisabled, 0x02, S::kSwitchOnDisabled, 0},
    {S::kSwitchOnDisabled, 0x06, S::kReadyToSwitchOn, 2},
    {S::kSwitchOnDisabled, 0x07, S::kSwitchOnDisabled, 0},
    {S::kSwitchOnDisabled, 0x0F, S::kSwitchOnDisabled, 0},
    {S::kSwitchOnDisabled, 0x80, S::kSwitchOnDisabled, 0},
    {S::kReadyToSwitchOn, 0x00, S::kSwitchOnDisabled, 7},
    {S::kReadyToSwitchOn, 0x02, S::kSwitchOnDisabled, 7},
    {S::kReadyToSwitchOn, 0x06, S::kReadyToSwitchOn, 0},
    {S::kReadyToSwitchOn, 0x07, S::kSwitchedOn, 3},
    {S::kReadyToSwitchOn, 0x0F, S::kOperationEnabled, 4},  // 3 then 4
    {S::kReadyToSwitchOn, 0x80, S::kReadyToSwitchOn, 0},
    {S::kSwitchedOn, 0x00, S::kSwitchOnDisabled, 10},
    {S::kSwitchedOn, 0x02, S::kSwitchOnDisabled, 10},
    {S::kSwitchedOn, 0x06, S::kReadyToSwitchOn, 6},
    {S::kSwitchedOn, 0x07, S::kSwitchedOn, 0},
    {S::kSwitchedOn, 0x0F, S::kOperationEnabled, 4},
    {S::kSwitchedOn, 0x80, S::kSwitchedOn, 0},
    {S::kOperationEnabled, 0x00, S::kSwitchOnDisabled, 9},
    {S::kOperationEnabled, 0x02, S::kQuickStopActive, 11},
    {S::kOperationEnabled, 0x06, S::kReadyToSwitchOn, 8},
    {S::kOperationEnabled, 0x07, S::kSwitchedOn, 5},
    {S::kOperationEnabled, 0x0F, S::kOperationEnabled, 0},
    {S::kOperationEnabled, 0x80, S::kOperationEnabled, 0},
    {S::kQuickStopActive, 0x00, S::kSwitchOnDisabled, 12},
    {S::kQuickStopActive, 0x02, S::kQuickStopActive, 0},
    {S::kQuickStopActive, 0x06, S::kQuickStopActive, 0},
    {S::kQuickStopActive, 0x07, S::kQuickStopActive, 0},
    {S::kQuickStopActive, 0x0F, S::kQuickStopActive, 0},  // 16 only with 0x605A 5..8
    {S::kQuickStopActive, 0x80, S::kQuickStopActive, 0},
    {S::kFault, 0x00, S::kFault, 0},
    {S::kFault, 0x02, S::kFault, 0},
    {S::kFault, 0x06, S::kFault, 0},
    {S::kFault, 0x07, S::kFault, 0},
    {S::kFault, 0x0F, S::kFault, 0},
    {S::kFault, 0x80, S::kSwitchOnDisabled, 15},
    {S::kFaultReactionActive, 0x00, S::kFaultReactionActive, 0},
    {S::kFaultReactionActive, 0x06, S::kFaultReactionActive, 0},
    {S::kFaultReactionActive, 0x0F, S::kFaultReactionActive, 0},
    {S::kFaultReactionActive, 0x80, S::kFaultReactionActive, 0},
    {S::kNotReadyToSwitchOn, 0x06, S::kNotReadyToSwitchOn, 0},
    {S::kNotReadyToSwitchOn, 0x0F, S::kNotReadyToSwitchOn, 0},
    {S::kNotReadyToSwitchOn, 0x80, S::kNotReadyToSwitchOn, 0},
};

TEST(Cia402StateMachine, EveryStateAndCommand) {
  for (const Row& r : kTable) {
    Cia402StateMachine sm;
    sm.force(r.from);
    const int t = sm.on_controlword(r.cw, {});
    EXPECT_EQ(sm.state(), r.to) << to_string(r.from) << " cw " << r.cw;
    EXPECT_EQ(t, r.transition) << to_string(r.from) << " cw " << r.cw;
  }
}

TEST(Cia402StateMachine, QuickStopHoldAllowsTransition16) {
  Cia402StateMachine sm;
  sm.force(S::kQuickStopActive);
  Cia402StateMachine::Conditions c;
  c.quick_stop_holds = true;
  EXPECT_EQ(sm.on_controlword(0x0F, c), 16);
  EXPECT_EQ(sm.state(), S::kOperationEnabled);
}

TEST(Cia402StateMachine, SwitchOnNeedsMainVoltage) {
  Cia402StateMachine sm;
  sm.force(S::kReadyToSwitchOn);
  Cia402StateMachine::Conditions c;
  c.main_voltage = false;
  EXPECT_EQ(sm.on_controlword(0x07, c), 0);
  EXPECT_EQ(sm.on_controlword(0x0F, c), 0);
  EXPECT_EQ(sm.state(), S::kReadyToSwitchOn);
  EXPECT_EQ(sm.on_controlword(0x00, c), 7) << "going down needs no voltage";
}

TEST(Cia402StateMachine, FaultResetNeedsARisingEdge) {
  Cia402StateMachine sm;
  EXPECT_EQ(sm.power_on(), 0);
  EXPECT_EQ(sm.self_test_done(), 1);
  EXPECT_EQ(sm.on_controlword(0x80, {}), 0);  // bit 7 high before the fault
  EXPECT_EQ(sm.fault(), 13);
  EXPECT_EQ(sm.fault(), 0) << "no second fault reaction";
  EXPECT_EQ(sm.on_controlword(0x80, {}), 0) << "reaction still active";
  EXPECT_EQ(sm.fault_reaction_done(), 14);
  EXPECT_EQ(sm.on_controlword(0x80, {}), 0) << "bit 7 was already high: no edge";
  Cia402StateMachine::Conditions sticky;
  sticky.fault_reset_works = false;
  EXPECT_EQ(sm.on_controlword(0x00, sticky), 0);
  EXPECT_EQ(sm.on_controlword(0x80, sticky), 0) << "a fault that persists";
  EXPECT_EQ(sm.on_controlword(0x00, {}), 0);
  EXPECT_EQ(sm.on_controlword(0x80, {}), 15);
  EXPECT_EQ(sm.state(), S::kSwitchOnDisabled);
  EXPECT_EQ(sm.on_controlword(0x86, {}), 0) << "bit 7 high: no other command";
  EXPECT_EQ(sm.on_controlword(0x06, {}), 2);
}

TEST(Cia402StateMachine, DeviceSideTransitions) {
  Cia402StateMachine sm;
  for (S s : {S::kReadyToSwitchOn, S::kSwitchedOn, S::kOperationEnabled, S::kQuickStopActive}) {
    sm.force(s);
    EXPECT_NE(sm.disable_voltage(), 0) << to_string(s);
    EXPECT_EQ(sm.state(), S::kSwitchOnDisabled);
  }
  sm.force(S::kFault);
  EXPECT_EQ(sm.disable_voltage(), 0);
  sm.force(S::kOperationEnabled);
  EXPECT_EQ(sm.quick_stop(), 11);
  EXPECT_EQ(sm.quick_stop_done(), 12);
  EXPECT_EQ(sm.quick_stop_done(), 0);
  EXPECT_EQ(sm.self_test_done(), 0) << "only from not ready to switch on";
}

// The decoder against the mask formulation of CiA 402 (random controlwords).
TEST(Cia402StateMachine, DecodeMatchesTheCia402Masks) {
  std::mt19937_64 rng(ilcan::test::seed());
  for (std::uint64_t n = 0; n < ilcan::test::count(); ++n) {
    const auto cw = static_cast<std::uint16_t>(rng());
    Cia402Command expected = Cia402Command::kNone;
    if ((cw & 0x80) != 0) {
      expected = Cia402Command::kNone;
    } else if ((cw & 0x82) == 0x00) {
      expected = Cia402Command::kDisableVoltage;
    } else if ((cw & 0x86) == 0x02) {
      expected = Cia402Command::kQuickStop;
    } else if ((cw & 0x87) == 0x06) {
      expected = Cia402Command::kShutdown;
    } else if ((cw & 0x8F) == 0x07) {
      expected = Cia402Command::kSwitchOn;
    } else if ((cw & 0x8F) == 0x0F) {
      expected = Cia402Command::kEnableOperation;
    } else {
      FAIL() << "the masks cover every controlword, " << cw << " is not";
    }
    ASSERT_EQ(decode_controlword(cw), expected) << cw;
  }
}

TEST(Cia402StateMachine, StatuswordBitsDecodeBack) {
  for (S s : {S::kNotReadyToSwitchOn, S::kSwitchOnDisabled, S::kReadyToSwitchOn, S::kSwitchedOn,
              S::kOperationEnabled, S::kQuickStopActive, S::kFaultReactionActive, S::kFault}) {
    for (unsigned extra : {0x0000U, 0x0010U, 0x0200U, 0x0290U, 0x1A10U}) {
      EXPECT_EQ(drivers::canopen::decode_statusword(
                    static_cast<std::uint16_t>(statusword_state_bits(s) | extra)),
                s)
          << to_string(s) << " + " << extra;
    }
  }
}

// --- The emulated drive over the bus ---------------------------------------------------------

std::string sw_read(std::uint16_t sw) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "583#4B416000%02X%02X0000", sw & 0xFFU, sw >> 8);
  return buf;
}
std::string read_sw(DriveBench& b) { return b.rig.request("603#4041600000000000"); }

TEST(Cia402Drive, EnableSequenceStatuswords) {
  DriveBench b;
  EXPECT_EQ(read_sw(b), sw_read(0x0250));  // switch on disabled, voltage, remote
  b.cw(0x06);
  EXPECT_EQ(read_sw(b), sw_read(0x0231));
  b.cw(0x07);
  EXPECT_EQ(read_sw(b), sw_read(0x0233));
  b.cw(0x0F);
  EXPECT_EQ(read_sw(b), sw_read(0x0237)) << "mode 0: enabled, not following";
  EXPECT_EQ(b.rig.request("603#2F6060000A000000"), "583#6060600000000000");
  EXPECT_EQ(read_sw(b), sw_read(0x1237)) << "CST: drive follows the command value";
  EXPECT_EQ(b.rig.request("603#4061600000000000"), "583#4F6160000A000000");
  b.cw(0x07);
  EXPECT_EQ(read_sw(b), sw_read(0x0233));
  EXPECT_EQ(b.drive.last_transition(), 5);
  b.cw(0x0F);
  b.cw(0x06);
  EXPECT_EQ(b.drive.last_transition(), 8);
  b.cw(0x0F);  // 3 + 4 from ready to switch on
  EXPECT_EQ(b.drive.state(), DriveState::kOperationEnabled);
  b.cw(0x00);
  EXPECT_EQ(b.drive.last_transition(), 9);
  EXPECT_EQ(read_sw(b), sw_read(0x0250));
  b.cw(0x0F);  // invalid in switch on disabled: ignored
  EXPECT_EQ(b.drive.state(), DriveState::kSwitchOnDisabled);
}

TEST(Cia402Drive, NotReadyToSwitchOnDuringTheSelfTest) {
  DriveConfig c = node3();
  c.self_test_ns = 10 * kMs;
  DriveBench b(c, nullptr, false);
  b.rig.run_to(1 * kMs);
  b.rig.take();
  EXPECT_EQ(read_sw(b), sw_read(0x0210));
  b.cw(0x06);
  EXPECT_EQ(b.drive.state(), DriveState::kNotReadyToSwitchOn) << "ignored";
  b.rig.run_to(10 * kMs);
  EXPECT_EQ(read_sw(b), sw_read(0x0250));
  EXPECT_EQ(b.drive.last_transition(), 1);
}

DriveConfig spinning(double w0, std::int16_t qs_option) {
  DriveConfig c = node3();
  c.initial_mode = 10;
  c.quick_stop_option = qs_option;
  c.motor = {1e-4, 0.0, 0.0, w0};  // undamped: only the brake stops it
  return c;
}

void enable(DriveBench& b) {
  b.cw(0x06);
  b.cw(0x07);
  b.cw(0x0F);
  ASSERT_EQ(b.drive.state(), DriveState::kOperationEnabled);
}

void run_fine(DriveBench& b, std::int64_t dt, int n) {
  for (int i = 0; i < n; ++i) b.rig.run_for(dt);
}

TEST(Cia402Drive, QuickStopBrakesThenSwitchOnDisabled) {
  DriveBench b(spinning(100.0, 2));  // 3 Nm brake on 1e-4 kg m^2: stops in 3.3 ms
  enable(b);
  b.rig.send("603#2B40600002000000");
  b.rig.run_for(300 * kUs);
  EXPECT_EQ(b.drive.state(), DriveState::kQuickStopActive);
  EXPECT_DOUBLE_EQ(b.drive.torque_Nm(), -3.0);
  b.rig.take();
  EXPECT_EQ(read_sw(b), sw_read(0x0217));
  run_fine(b, 100 * kUs, 50);
  EXPECT_EQ(b.drive.state(), DriveState::kSwitchOnDisabled);
  EXPECT_EQ(b.drive.last_transition(), 12);
  EXPECT_LT(std::abs(b.drive.motor().velocity_rad_s()), 3.1);
  EXPECT_EQ(b.drive.torque_Nm(), 0.0);
}

TEST(Cia402Drive, QuickStopOption6HoldsAndReenables) {
  DriveBench b(spinning(-50.0, 6));
  enable(b);
  b.rig.send("603#2B40600002000000");
  b.rig.run_for(300 * kUs);
  EXPECT_DOUBLE_EQ(b.drive.torque_Nm(), 3.0) << "brakes against a negative speed";
  run_fine(b, 100 * kUs, 50);
  EXPECT_EQ(b.drive.state(), DriveState::kQuickStopActive);
  EXPECT_EQ(b.drive.torque_Nm(), 0.0) << "stopped, holding in quick stop active";
  b.cw(0x06);
  EXPECT_EQ(b.drive.state(), DriveState::kQuickStopActive) << "shutdown is ignored here";
  b.cw(0x0F);
  EXPECT_EQ(b.drive.last_transition(), 16);
  EXPECT_EQ(b.drive.state(), DriveState::kOperationEnabled);
}

TEST(Cia402Drive, QuickStopAtAStandstillIsOverAtOnce) {
  // A motor at rest when the quick stop comes (a drive enabled a moment ago): nothing to brake,
  // the quick stop is over at once. (The defect this spells out, a brake that ran on with
  // τ_b = 0 when the robot's plant, not the drive, moved the motor between the transition and
  // the drive's next check, shows only with the robot: scripts/soak.sh found it, 2-3 rad falls
  // in the enabling phase; this bench moves the motor through the drive and passes either way.)
  {
    // A rotor held at rest while its drive is enabled (the robot's PID holds the arm), that
    // gravity through the link pulls (5000 rad/s^2: past the standstill speed within one
    // device step) as soon as the drive no longer is.
    struct Loaded final : MotorModel {
      FirstOrderMotor m{{1e-4, 0.0, 0.0, 0.0}};
      const DriveEmulator* drive = nullptr;
      void apply_torque(double tau, double dt) noexcept override {
        if (drive == nullptr || drive->state() == DriveState::kOperationEnabled)
          m.set_state(m.position_rad(), 0.0);
        else
          m.apply_torque(tau - 0.5, dt);
      }
      double position_rad() const noexcept override { return m.position_rad(); }
      double velocity_rad_s() const noexcept override { return m.velocity_rad_s(); }
    } motor;
    DriveBench b(spinning(0.0, 2), &motor);
    motor.drive = &b.drive;
    enable(b);
    ASSERT_EQ(b.drive.motor().velocity_rad_s(), 0.0);
    b.cw(0x02);
    run_fine(b, 100 * kUs, 20);
    EXPECT_EQ(b.drive.state(), DriveState::kSwitchOnDisabled) << "option 2: done, transition 12";
    EXPECT_EQ(b.drive.torque_Nm(), 0.0);
  }
  {
    DriveBench b(spinning(0.0, 6));
    enable(b);
    b.cw(0x02);
    EXPECT_EQ(b.drive.state(), DriveState::kQuickStopActive) << "option 6 holds";
    EXPECT_FALSE(b.drive.quick_stop_braking());
    b.rig.take();
    EXPECT_EQ(read_sw(b), sw_read(0x0617)) << "bit 10: the quick stop is over";
  }
}

TEST(Cia402Drive, TargetReachedInQuickStopActiveOnceHalted) {
  DriveBench b(spinning(-50.0, 6));
  enable(b);
  b.rig.send("603#2B40600002000000");
  b.rig.run_for(300 * kUs);
  b.rig.take();
  EXPECT_EQ(read_sw(b), sw_read(0x0217)) << "braking: bit 10 clear";
  run_fine(b, 100 * kUs, 50);
  b.rig.take();
  EXPECT_EQ(read_sw(b), sw_read(0x0617)) << "halted: bit 10 set (CiA 402)";
}

TEST(Cia402Drive, QuickStopOption0CoastsAtOnce) {
  DriveBench b(spinning(100.0, 0));
  enable(b);
  b.cw(0x02);
  EXPECT_EQ(b.drive.state(), DriveState::kSwitchOnDisabled);
  EXPECT_EQ(b.drive.torque_Nm(), 0.0);
  EXPECT_NEAR(b.drive.motor().velocity_rad_s(), 100.0, 1e-9) << "coasting, undamped";
}

TEST(Cia402Drive, FaultEmcyAndResetEdge) {
  DriveBench b;
  b.rig.command({"603#2F6060000A000000"});
  enable(b);
  b.drive.inject_fault(0x2310);  // over-current
  b.rig.send("603#4041600000000000");
  b.rig.run_for(500 * kUs);
  EXPECT_EQ(b.rig.take(), (Frames{"083#1023030000000000", sw_read(0x021F)}));
  b.rig.run_for(2 * kMs);
  EXPECT_EQ(read_sw(b), sw_read(0x0218));
  EXPECT_EQ(b.rig.request("603#403F600000000000"), "583#4B3F600010230000");
  EXPECT_EQ(b.rig.request("603#4001100000000000"), "583#4F01100003000000");
  b.cw(0x0F);  // enable in fault: ignored
  EXPECT_EQ(b.drive.state(), DriveState::kFault);
  b.rig.send("603#2B40600080000000");
  b.rig.run_for(2 * kMs);
  // The EMCY is queued while the write is handled, before the SDO answer.
  EXPECT_EQ(b.rig.take(), (Frames{"083#0000000000000000", "583#6040600000000000"}));
  EXPECT_EQ(b.drive.state(), DriveState::kSwitchOnDisabled);
  EXPECT_EQ(b.drive.last_transition(), 15);
  EXPECT_EQ(b.rig.request("603#403F600000000000"), "583#4B3F600000000000");
  EXPECT_EQ(b.rig.request("603#4001100000000000"), "583#4F01100000000000");
  b.cw(0x80);  // still high: nothing
  b.cw(0x06);
  EXPECT_EQ(b.drive.state(), DriveState::kReadyToSwitchOn);
}

TEST(Cia402Drive, FaultResetEdgeOverRpdo) {
  DriveBench b;
  b.start();
  b.drive.inject_fault(0x8611);  // following error
  b.rig.run_for(2 * kMs);
  EXPECT_EQ(b.rig.take(), Frames{"083#1186210000000000"});  // register: generic + profile
  for (int i = 0; i < 3; ++i) {
    b.rig.send("203#80000000");  // bit 7 held over three cycles
    b.rig.send("080#");
    b.rig.run_for(1 * kMs);
  }
  EXPECT_EQ(b.drive.state(), DriveState::kSwitchOnDisabled);
  const auto heard = b.rig.take();
  EXPECT_EQ(std::count(heard.begin(), heard.end(), "083#0000000000000000"), 1) << "one reset";
  b.drive.inject_fault(0x8611);
  b.rig.run_for(2 * kMs);
  b.rig.take();
  b.rig.send("203#80000000");
  b.rig.send("080#");
  b.rig.run_for(1 * kMs);
  EXPECT_EQ(b.drive.state(), DriveState::kFault) << "bit 7 never went low since the last reset";
  b.rig.command({"203#00000000", "080#"});
  b.rig.command({"203#80000000", "080#"});
  EXPECT_EQ(b.drive.state(), DriveState::kSwitchOnDisabled);
}

TEST(Cia402Drive, StickyFaultIsNotReset) {
  DriveBench b;
  b.drive.set_sticky_fault(true);
  b.drive.inject_fault(0x5000);
  b.rig.run_for(2 * kMs);
  b.cw(0x00);
  b.cw(0x80);
  EXPECT_EQ(b.drive.state(), DriveState::kFault);
  b.drive.set_sticky_fault(false);
  b.cw(0x00);
  b.cw(0x80);
  EXPECT_EQ(b.drive.state(), DriveState::kSwitchOnDisabled);
}

TEST(Cia402Drive, BootsInFault) {
  DriveBench b(node3(), nullptr, false);
  b.drive.set_boot_fault(0x5000);
  b.rig.run_to(1 * kMs);
  EXPECT_EQ(b.rig.take(), (Frames{"703#00", "083#0050010000000000"}));
  EXPECT_EQ(read_sw(b), sw_read(0x0218));
  EXPECT_EQ(b.rig.request("603#403F600000000000"), "583#4B3F600000500000");
  b.drive.set_boot_fault(0);
  b.cw(0x80);
  EXPECT_EQ(b.drive.state(), DriveState::kSwitchOnDisabled);
  b.drive.set_boot_fault(0x5000);
  b.rig.send("000#8103");  // reset node: in fault again
  b.rig.run_for(2 * kMs);
  EXPECT_EQ(b.rig.take(), (Frames{"703#00", "083#0050010000000000"}));
  EXPECT_EQ(b.drive.state(), DriveState::kFault);
}

TEST(Cia402Drive, ReportsAWrongMode) {
  DriveBench b;
  b.rig.command({"603#2F6060000A000000"});
  b.drive.report_mode(8);
  EXPECT_EQ(b.rig.request("603#4061600000000000"), "583#4F61600008000000");
  EXPECT_EQ(b.rig.request("603#4060600000000000"), "583#4F6060000A000000");
  b.drive.report_mode(std::nullopt);
  EXPECT_EQ(b.rig.request("603#4061600000000000"), "583#4F6160000A000000");
}

TEST(Cia402Drive, UnderVoltageLeavesOperationEnabled) {
  DriveBench b;
  b.rig.command({"603#2F6060000A000000"});
  enable(b);
  b.drive.set_main_voltage(false);
  b.rig.run_for(2 * kMs);
  EXPECT_EQ(b.rig.take(), Frames{"083#2032050000000000"});  // 0x3220, voltage
  EXPECT_EQ(b.drive.state(), DriveState::kSwitchOnDisabled);
  EXPECT_EQ(b.drive.last_transition(), 9);
  EXPECT_EQ(read_sw(b), sw_read(0x02C0)) << "no voltage enabled, warning";
  b.cw(0x06);
  EXPECT_EQ(read_sw(b), sw_read(0x02A1));
  b.cw(0x07);
  EXPECT_EQ(b.drive.state(), DriveState::kReadyToSwitchOn) << "switch on refused";
  b.drive.set_main_voltage(true);
  b.rig.run_for(2 * kMs);
  EXPECT_EQ(b.rig.take(), Frames{"083#0000000000000000"});
  b.cw(0x07);
  EXPECT_EQ(read_sw(b), sw_read(0x0233));
}

TEST(Cia402Drive, EmcyInOperationWithoutAStateChange) {
  DriveBench b;
  b.rig.command({"603#2F6060000A000000", "000#0103"});
  enable(b);
  b.drive.raise_emcy(0x8611);
  b.rig.run_for(2 * kMs);
  EXPECT_EQ(b.rig.take(), Frames{"083#1186210000000000"});
  EXPECT_EQ(b.drive.state(), DriveState::kOperationEnabled);
  b.rig.command({"000#0203"});
  b.drive.raise_emcy(0x8611);
  b.rig.run_for(2 * kMs);
  EXPECT_TRUE(b.rig.take().empty()) << "no EMCY in stopped";
}

TEST(Cia402Drive, FaultWithoutReactionTime) {
  DriveConfig c = node3();
  c.fault_reaction_ns = 0;
  DriveBench b(c);
  b.drive.inject_fault(0x2310);
  EXPECT_EQ(b.drive.state(), DriveState::kFault);
  EXPECT_EQ(b.drive.last_transition(), 14);
}

}  // namespace
}  // namespace ilcan::sim::test
