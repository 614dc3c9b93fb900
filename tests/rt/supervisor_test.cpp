// The safety supervisor on its own: every stop cause maps to its category, the first cause is
// latched (later ones only count), the message names joint, value, limit and cycle, overruns
// below the limit are survived. Bus-side inputs come from a real BusExchange fed by a scripted
// CanBus (the frames a drive would send), or from BusEvents written by hand.
#include "ilcan/rt/supervisor.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <deque>
#include <limits>
#include <string>
#include <vector>

#include "ilcan/config/robot_config.hpp"
#include "ilcan/drivers/emcy.hpp"
#include "ilcan/drivers/error_frame.hpp"
#include "ilcan/drivers/pdo.hpp"
#include "ilcan/rt/bus_exchange.hpp"
#include "ilcan/rt/controller.hpp"

using namespace ilcan;
using rt::StopCategory;
using rt::StopCause;

namespace {

config::RobotConfig default_config() {
  return config::load_robot_config(std::string(ILCAN_SOURCE_DIR) + "/config/default.yaml");
}

// A CanBus whose receive() hands out what the test queued; send() accepts everything.
class ScriptBus final : public drivers::CanBus {
 public:
  explicit ScriptBus(std::size_t interfaces) : n_(interfaces) {}
  std::size_t interface_count() const noexcept override { return n_; }
  std::string_view interface_name(std::size_t) const noexcept override { return "script"; }
  bool fd_capable(std::size_t) const noexcept override { return false; }
  drivers::SendResult send(std::size_t, std::span<const drivers::CanFrame> f) noexcept override {
    return {f.size(), drivers::BusStatus::kOk};
  }
  std::size_t receive(std::span<drivers::RxFrame> out) noexcept override {
    std::size_t n = 0;
    while (n < out.size() && !queue_.empty()) {
      out[n++] = queue_.front();
      queue_.pop_front();
    }
    return n;
  }
  const drivers::BusCounters& counters(std::size_t) const noexcept override { return c_; }
  void push_rx(const drivers::RxFrame& r) { queue_.push_back(r); }
  void push(const drivers::CanFrame& f, std::uint8_t iface) {
    drivers::RxFrame r;
    r.frame = f;
    r.iface = iface;
    queue_.push_back(r);
  }

 private:
  std::size_t n_;
  std::deque<drivers::RxFrame> queue_;
  drivers::BusCounters c_{};
};

// Every joint fresh with the given statusword (bus of each joint from the configuration).
// And the IMU's accelerometer sample (its counter counting on), so that the IMU is not lost.
void feed_imu(ScriptBus& bus, const config::RobotConfig& cfg) {
  static std::uint16_t counter = 0;
  drivers::canopen::ImuTpdo imu{};
  imu.counter = counter++;
  bus.push(drivers::canopen::encode_imu_tpdo(1, cfg.imu->node, imu),
           static_cast<std::uint8_t>(cfg.bus_index(cfg.imu->bus)));
}

void feed_all(ScriptBus& bus, const config::RobotConfig& cfg, std::uint16_t sw = 0x1237) {
  for (const auto& j : cfg.joints)
    bus.push(drivers::canopen::encode_drive_tpdo1(j.node, {sw, 0, 0}),
             static_cast<std::uint8_t>(cfg.bus_index(j.bus)));
  static std::uint16_t counter = 0x8000;
  drivers::canopen::ImuTpdo imu{};
  imu.counter = counter++;
  bus.push(drivers::canopen::encode_imu_tpdo(1, cfg.imu->node, imu),
           static_cast<std::uint8_t>(cfg.bus_index(cfg.imu->bus)));
}

struct Fixture {
  config::RobotConfig cfg = default_config();
  ScriptBus bus{3};
  rt::BusExchange ex{cfg, bus, {}, 0};
  rt::Supervisor sup{cfg};
  bool enabled[6] = {true, true, true, true, true, true};

  const rt::StopReason& bus_cycle(std::uint64_t cycle, std::span<const rt::BusEvent> extra = {}) {
    ex.receive(0);
    if (!extra.empty()) return sup.check_bus(cycle, extra, ex, enabled);
    return sup.check_bus(cycle, ex.events(), ex, enabled);
  }
  std::string text() const { return rt::describe(sup.reason(), cfg); }
};

bool has(const std::string& s, const std::string& part) {
  return s.find(part) != std::string::npos;
}

std::vector<rt::JointCheck> quiet_joints() {
  return std::vector<rt::JointCheck>(6, rt::JointCheck{1.0, 1.0, 0.0, 0.5});
}

TEST(Supervisor, EveryCauseHasTheDocumentedCategory) {
  for (const StopCause c :
       {StopCause::kFeedbackMissing, StopCause::kHeartbeatLost, StopCause::kEmcy,
        StopCause::kDriveLeftOperation, StopCause::kBusOff, StopCause::kBusDown,
        StopCause::kNonFinite, StopCause::kEnableTimeout, StopCause::kDeviceReset,
        StopCause::kNmtStateLost, StopCause::kForeignFrame, StopCause::kEventOverflow,
        StopCause::kTxRefused, StopCause::kStatusBits, StopCause::kStartPosition,
        StopCause::kClockError, StopCause::kLateCycle, StopCause::kOperatorImmediate})
    EXPECT_EQ(rt::category_of(c), StopCategory::kImmediate) << rt::to_string(c);
  for (const StopCause c :
       {StopCause::kFollowingError, StopCause::kVelocityLimit, StopCause::kTorqueLimit,
        StopCause::kErrorPassive, StopCause::kOverruns, StopCause::kOverrunRate,
        StopCause::kPositionLimit, StopCause::kSaturation, StopCause::kEmcyWarning,
        StopCause::kImuLost, StopCause::kOperator})
    EXPECT_EQ(rt::category_of(c), StopCategory::kControlled) << rt::to_string(c);
  EXPECT_EQ(rt::category_of(StopCause::kNone), StopCategory::kNone);
  const config::RobotConfig cfg = default_config();
  EXPECT_EQ(rt::describe(rt::StopReason{}, cfg), "no stop");
}

TEST(Supervisor, QuietCyclesDoNotStop) {
  Fixture f;
  const auto j = quiet_joints();
  for (std::uint64_t k = 0; k < 1000; ++k) {
    feed_all(f.bus, f.cfg);
    f.bus_cycle(k);
    f.sup.check_control(k, j);
    f.sup.check_overruns(k, k % 10);  // up to 9 in a row: below the limit of 10
  }
  EXPECT_FALSE(f.sup.stopped()) << f.text();
  EXPECT_EQ(f.sup.later_causes(), 0U);
}

TEST(Supervisor, FeedbackMissingAfterTheTimeoutNamesJointAndCycles) {
  Fixture f;
  // Joint 3 (index 2) falls silent; the others keep sending.
  for (std::uint64_t k = 0; k < 10; ++k) {
    for (std::size_t i = 0; i < 6; ++i)
      if (i != 2 || k == 0)
        f.bus.push(drivers::canopen::encode_drive_tpdo1(f.cfg.joints[i].node, {0x1237, 0, 0}),
                   static_cast<std::uint8_t>(f.cfg.bus_index(f.cfg.joints[i].bus)));
    feed_imu(f.bus, f.cfg);
    f.bus_cycle(100 + k);
    // Missing 1..3 cycles is tolerated (feedback_timeout_cycles = 3), the 4th stops.
    if (k < 4) {
      EXPECT_FALSE(f.sup.stopped()) << k << ": " << f.text();
    }
  }
  ASSERT_TRUE(f.sup.stopped());
  const rt::StopReason& r = f.sup.reason();
  EXPECT_EQ(r.cause, StopCause::kFeedbackMissing);
  EXPECT_EQ(r.category(), StopCategory::kImmediate);
  EXPECT_EQ(r.joint, 2);
  EXPECT_EQ(r.value, 4.0);
  EXPECT_EQ(r.limit, 3.0);
  EXPECT_EQ(r.cycle, 104U);
  const std::string m = f.text();
  EXPECT_EQ(m,
            "cycle 104: feedback missing on joint 3 (node 3 on can0): no TPDO for 4 cycles "
            "(limit 3) — immediate stop (zero torque, quick stop)");
  EXPECT_GT(f.sup.later_causes(), 0U);  // cycles 105..109 found it again
}

TEST(Supervisor, HeartbeatLostNamesJointAndSilence) {
  Fixture f;
  feed_all(f.bus, f.cfg);
  const rt::BusEvent e{rt::BusEventKind::kHeartbeatLost, 4, 1, 0x705, 312, 300, 7};
  f.bus_cycle(7, std::span(&e, 1));
  EXPECT_EQ(f.sup.reason().cause, StopCause::kHeartbeatLost);
  EXPECT_EQ(f.sup.reason().category(), StopCategory::kImmediate);
  EXPECT_EQ(f.text(),
            "cycle 7: heartbeat lost on joint 5 (node 5 on can1): silent for 312 ms — "
            "immediate stop (zero torque, quick stop)");
}

TEST(Supervisor, HeartbeatLostOfTheImuSaysSo) {
  Fixture f;
  feed_all(f.bus, f.cfg);
  const rt::BusEvent e{rt::BusEventKind::kHeartbeatLost, rt::kImuDevice, 2, 0x714, 400, 300, 9};
  f.bus_cycle(9, std::span(&e, 1));
  // The IMU is lost, the drives are not: a controlled halt.
  EXPECT_EQ(f.sup.reason().cause, StopCause::kImuLost);
  EXPECT_EQ(f.sup.reason().category(), StopCategory::kControlled);
  EXPECT_EQ(f.sup.reason().joint, rt::kNoJoint);
  EXPECT_TRUE(has(f.text(), "IMU lost: heartbeat silent for 400 ms")) << f.text();
}

TEST(Supervisor, EmcyFromTheBusStopsAndAnErrorResetDoesNot) {
  Fixture f;
  feed_all(f.bus, f.cfg);
  // 0x0000 is "error reset / no error": no stop.
  drivers::canopen::Emcy reset;
  reset.node = 1;
  f.bus.push(drivers::canopen::encode_emcy(reset), 0);
  f.bus_cycle(1);
  EXPECT_FALSE(f.sup.stopped()) << f.text();
  feed_all(f.bus, f.cfg);
  drivers::canopen::Emcy em;
  em.node = 2;
  em.code = 0x2310;
  em.error_register = 0x03;
  f.bus.push(drivers::canopen::encode_emcy(em), 0);
  // The drive reports fault in the same cycle: control of it is lost, an immediate stop.
  for (const auto& j : f.cfg.joints)
    f.bus.push(drivers::canopen::encode_drive_tpdo1(
                   j.node, {j.node == 2 ? std::uint16_t{0x0218} : std::uint16_t{0x1237}, 0, 0}),
               static_cast<std::uint8_t>(f.cfg.bus_index(j.bus)));
  f.bus_cycle(2);
  ASSERT_EQ(f.sup.reason().cause, StopCause::kEmcy) << f.text();
  EXPECT_EQ(f.sup.reason().joint, 1);
  EXPECT_EQ(f.sup.reason().value, 0x2310);
  EXPECT_EQ(f.text(),
            "cycle 2: EMCY on joint 2 (node 2 on can0): error code 0x2310, error "
            "register 0x03 — immediate stop (zero torque, quick stop)");
}

TEST(Supervisor, EmcyOfADriveStillEnabledIsAWarningAndAControlledHalt) {
  Fixture f;
  feed_all(f.bus, f.cfg);
  f.bus_cycle(1);
  drivers::canopen::Emcy em;
  em.node = 5;
  em.code = 0x4210;  // excess temperature
  em.error_register = 0x09;
  f.bus.push(drivers::canopen::encode_emcy(em), 1);
  feed_all(f.bus, f.cfg);  // still operation enabled
  f.bus_cycle(2);
  ASSERT_EQ(f.sup.reason().cause, StopCause::kEmcyWarning) << f.text();
  EXPECT_EQ(f.sup.reason().category(), StopCategory::kControlled);
  EXPECT_EQ(f.sup.reason().joint, 4);
  // The drive faults afterwards: the halt escalates.
  feed_all(f.bus, f.cfg, 0x0218);
  f.bus_cycle(3);
  EXPECT_EQ(f.sup.escalation().cause, StopCause::kDriveLeftOperation);
}

TEST(Supervisor, ImuLostIsAControlledHalt) {
  Fixture f;
  for (std::uint64_t k = 0; k < 3; ++k) {
    feed_all(f.bus, f.cfg);
    f.bus_cycle(k);
  }
  EXPECT_FALSE(f.sup.stopped()) << f.text();
  for (std::uint64_t k = 3; k < 10; ++k) {  // the drives go on, the IMU is silent
    for (const auto& j : f.cfg.joints)
      f.bus.push(drivers::canopen::encode_drive_tpdo1(j.node, {0x1237, 0, 0}),
                 static_cast<std::uint8_t>(f.cfg.bus_index(j.bus)));
    f.bus_cycle(k);
  }
  ASSERT_EQ(f.sup.reason().cause, StopCause::kImuLost) << f.text();
  EXPECT_EQ(f.sup.reason().category(), StopCategory::kControlled);
  EXPECT_EQ(f.sup.reason().cycle, 6U);  // 4 cycles without a sample (limit 3)
}

TEST(Supervisor, AForeignMasterFrameIsAnImmediateStopAndOurEchoIsNot) {
  Fixture f;
  feed_all(f.bus, f.cfg);
  drivers::RxFrame echo;
  echo.frame.id = 0x080;  // our own SYNC, echoed back
  echo.tx_echo = true;
  drivers::CanFrame nmt;
  nmt.id = 0x000;
  nmt.len = 2;
  nmt.data[0] = 0x02;  // NMT stop, from somebody else
  f.bus.push_rx(echo);
  f.bus_cycle(1);
  EXPECT_FALSE(f.sup.stopped()) << f.text();
  f.bus.push(nmt, 2);
  feed_all(f.bus, f.cfg);
  f.bus_cycle(2);
  ASSERT_EQ(f.sup.reason().cause, StopCause::kForeignFrame) << f.text();
  EXPECT_EQ(f.sup.reason().bus, 2);
  EXPECT_TRUE(has(f.text(), "another master on the bus on bus can2: frame 0x000")) << f.text();
}

TEST(Supervisor, DriveLeavingOperationEnabledStopsOnlyWhenItWasEnabled) {
  Fixture f;
  // Not enabled yet (booting): switch on disabled is fine.
  for (bool& e : f.enabled) e = false;
  feed_all(f.bus, f.cfg, 0x0250);
  f.bus_cycle(1);
  EXPECT_FALSE(f.sup.stopped()) << f.text();
  for (bool& e : f.enabled) e = true;
  feed_all(f.bus, f.cfg);
  f.bus_cycle(2);
  EXPECT_FALSE(f.sup.stopped()) << f.text();
  for (const auto& j : f.cfg.joints)
    f.bus.push(drivers::canopen::encode_drive_tpdo1(
                   j.node, {j.node == 6 ? std::uint16_t{0x0218} : std::uint16_t{0x1237}, 0, 0}),
               static_cast<std::uint8_t>(f.cfg.bus_index(j.bus)));
  f.bus_cycle(3);
  ASSERT_EQ(f.sup.reason().cause, StopCause::kDriveLeftOperation) << f.text();
  EXPECT_EQ(f.sup.reason().joint, 5);
  EXPECT_EQ(f.sup.reason().value, 0x0218);
  EXPECT_TRUE(has(f.text(),
                  "cycle 3: drive left operation enabled on joint 6 (node 6 on can1): "
                  "statusword 0x0218"))
      << f.text();
  EXPECT_TRUE(has(f.text(), "immediate stop")) << f.text();
}

TEST(Supervisor, BusOffErrorFrameIsAnImmediateStopNamingTheBus) {
  Fixture f;
  feed_all(f.bus, f.cfg);
  f.bus.push(drivers::make_error_frame(drivers::kErrBusOff, 0, 0, 0), 1);
  f.bus_cycle(44);
  ASSERT_EQ(f.sup.reason().cause, StopCause::kBusOff) << f.text();
  EXPECT_EQ(f.sup.reason().bus, 1);
  EXPECT_EQ(f.sup.reason().category(), StopCategory::kImmediate);
  EXPECT_EQ(f.text(),
            "cycle 44: bus-off on bus can1: error classes 0x040 — immediate stop (zero "
            "torque, quick stop) on the other buses; unreachable on can1: j4 (node 4), j5 (node "
            "5), j6 (node 6) — nothing more is sent there; each stops itself when the master "
            "heartbeat stops (0x1016 consumer time 20 ms, then 0x6007 = 1: fault)");
}

// Under ilcan-rt --bus the buses run on other interfaces: the stop names both.
TEST(Supervisor, ALostBusIsNamedWithTheInterfaceItRunsOn) {
  Fixture f;
  feed_all(f.bus, f.cfg);
  f.bus.push(drivers::make_error_frame(drivers::kErrBusOff, 0, 0, 0), 1);
  f.bus_cycle(44);
  config::RobotConfig mapped = f.cfg;
  mapped.buses[1].interface = "vcan1";
  const std::string text = rt::describe(f.sup.reason(), mapped);
  EXPECT_TRUE(has(text, "bus-off on bus can1 (vcan1): error classes 0x040")) << text;
  EXPECT_TRUE(has(text, "unreachable on can1 (vcan1): j4 (node 4), j5 (node 5), j6")) << text;
}

TEST(Supervisor, ErrorPassiveIsAControlledHaltAndAWarningIsNothing) {
  Fixture f;
  feed_all(f.bus, f.cfg);
  f.bus.push(drivers::make_error_frame(drivers::kErrCrtl, drivers::kCtrlTxWarning, 96, 0), 0);
  f.bus_cycle(1);
  EXPECT_FALSE(f.sup.stopped()) << f.text();
  feed_all(f.bus, f.cfg);
  f.bus.push(drivers::make_error_frame(drivers::kErrCrtl | drivers::kErrCnt,
                                       drivers::kCtrlRxPassive, 0, 130),
             2);
  f.bus_cycle(2);
  ASSERT_EQ(f.sup.reason().cause, StopCause::kErrorPassive) << f.text();
  EXPECT_EQ(f.sup.reason().bus, 2);
  EXPECT_EQ(f.sup.reason().category(), StopCategory::kControlled);
  EXPECT_EQ(f.sup.reason().limit, 130.0);  // tx << 8 | rx
  EXPECT_TRUE(has(f.text(), "cycle 2: error-passive on bus can2: error classes 0x204")) << f.text();
  EXPECT_TRUE(has(f.text(), "controlled halt")) << f.text();
}

TEST(Supervisor, RefusedFramesStopWhenTheBusIsDownOrAfterThreeCyclesInARow) {
  Fixture f;
  f.sup.check_transmit(5, 2, drivers::BusStatus::kNoBuffers, 0);
  f.sup.check_transmit(6, 1, drivers::BusStatus::kNoBuffers, 0);
  f.sup.check_transmit(7, 0, drivers::BusStatus::kOk, 0);  // a good cycle resets the count
  f.sup.check_transmit(8, 1, drivers::BusStatus::kWouldBlock, 0);
  f.sup.check_transmit(9, 1, drivers::BusStatus::kNoBuffers, 0);
  EXPECT_FALSE(f.sup.stopped()) << "ENOBUFS for two cycles is survived: " << f.text();
  f.sup.check_transmit(10, 1, drivers::BusStatus::kNoBuffers, 2);
  ASSERT_EQ(f.sup.reason().cause, StopCause::kTxRefused) << f.text();
  EXPECT_EQ(f.sup.reason().bus, 2);
  EXPECT_EQ(f.sup.reason().category(), StopCategory::kImmediate);
  rt::Supervisor s(f.cfg);
  s.check_transmit(6, 7, drivers::BusStatus::kDown, 1);
  ASSERT_EQ(s.reason().cause, StopCause::kBusDown);
  EXPECT_EQ(s.reason().category(), StopCategory::kImmediate);
  EXPECT_EQ(rt::describe(s.reason(), f.cfg),
            "cycle 6: bus refuses frames on bus can1: interface down — immediate stop "
            "(zero torque, quick stop) on the other buses; unreachable on can1: j4 (node 4), j5 "
            "(node 5), j6 (node 6) — nothing more is sent there; each stops itself when the "
            "master heartbeat stops (0x1016 consumer time 20 ms, then 0x6007 = 1: fault)");
}

TEST(Supervisor, OverrunRateOverTheWindow) {
  Fixture f;  // 50 per mille of 1000 cycles allowed
  for (std::uint64_t c = 0; c < 3000; ++c) f.sup.check_timing(c, c % 25 == 0, 1, 0.0, false);
  EXPECT_FALSE(f.sup.stopped()) << "40 per mille: " << f.text();
  rt::Supervisor s(f.cfg);
  std::uint64_t c = 0;
  while (!s.stopped() && c < 3000) {
    s.check_timing(c, c % 15 == 0, 1, 0.0, false);
    ++c;
  }
  ASSERT_EQ(s.reason().cause, StopCause::kOverrunRate);
  EXPECT_GT(s.reason().value, 50.0);
  EXPECT_LT(s.reason().value, 52.0);  // found when the rate passed the limit
}

TEST(Supervisor, FollowingErrorNamesJointValueAndLimit) {
  Fixture f;
  auto j = quiet_joints();
  j[3].reference_rad = 5.0;
  j[3].position_rad = 0.9;  // 4.1 rad > 4.0 rad (j4)
  f.sup.check_control(812, j);
  ASSERT_EQ(f.sup.reason().cause, StopCause::kFollowingError);
  EXPECT_EQ(f.sup.reason().joint, 3);
  EXPECT_NEAR(f.sup.reason().value, 4.1, 1e-12);
  EXPECT_EQ(f.sup.reason().limit, 4.0);
  EXPECT_EQ(f.text(),
            "cycle 812: following error on joint 4 (node 4 on can1): 4.1 rad > 4 rad "
            "(motor side) — controlled halt (hold position, then disable operation)");
  // Just below the limit: nothing.
  rt::Supervisor s2(f.cfg);
  j[3].position_rad = 1.0 + 1e-9;
  s2.check_control(1, j);
  EXPECT_FALSE(s2.stopped());
}

TEST(Supervisor, VelocityIsCheckedOnTheLoadSide) {
  Fixture f;
  auto j = quiet_joints();
  // j1: gear 120, load limit 2.8798 rad/s: 340 rad/s motor = 2.833 rad/s load is fine,
  // 350 rad/s motor = 2.9167 rad/s load is not.
  j[0].velocity_rad_s = -340.0;
  f.sup.check_control(10, j);
  EXPECT_FALSE(f.sup.stopped()) << f.text();
  j[0].velocity_rad_s = -350.0;
  f.sup.check_control(11, j);
  ASSERT_EQ(f.sup.reason().cause, StopCause::kVelocityLimit);
  EXPECT_EQ(f.sup.reason().joint, 0);
  EXPECT_NEAR(f.sup.reason().value, 350.0 / 120.0, 1e-12);
  EXPECT_TRUE(has(f.text(),
                  "cycle 11: velocity beyond limit on joint 1 (node 1 on can0): 2.917 "
                  "rad/s > 2.88 rad/s (load side)"))
      << f.text();
  EXPECT_EQ(f.sup.reason().category(), StopCategory::kControlled);
}

// A controlled halt holds where the stop found the robot: a position beyond its limit stays
// beyond it through the halt. Found again, it is the same finding (no escalation, not a later
// cause); a following error in the halt is new: the halt does not hold, that escalates.
TEST(Supervisor, APositionBeyondItsLimitFoundAgainInTheHaltDoesNotEscalate) {
  Fixture f;
  auto j = quiet_joints();
  j[1].reference_rad = j[1].position_rad = 1000.0;  // motor side: 8.3 rad load side, beyond
  f.sup.check_control(1, j);
  ASSERT_EQ(f.sup.reason().cause, StopCause::kPositionLimit) << f.text();
  EXPECT_EQ(f.sup.reason().category(), StopCategory::kControlled);
  f.sup.set_halting(true);
  for (std::uint64_t c = 2; c < 50; ++c) f.sup.check_control(c, j);
  EXPECT_FALSE(f.sup.escalation().stopped()) << rt::describe(f.sup.escalation(), f.cfg);
  EXPECT_EQ(f.sup.later_causes(), 0U);
  j[1].position_rad = 1010.0;  // 10 rad from the hold reference (limit 3)
  f.sup.check_control(50, j);
  EXPECT_EQ(f.sup.escalation().cause, StopCause::kFollowingError)
      << rt::describe(f.sup.escalation(), f.cfg);
}

TEST(Supervisor, TorqueActualMayExceedItsLimitOnlyByTheMargin) {
  Fixture f;
  auto j = quiet_joints();
  j[5].torque_actual_Nm = 1.5 * 1.019;  // j6: 1.5 Nm, margin 1.02
  f.sup.check_control(1, j);
  EXPECT_FALSE(f.sup.stopped()) << f.text();
  j[5].torque_actual_Nm = -1.5 * 1.03;
  f.sup.check_control(2, j);
  ASSERT_EQ(f.sup.reason().cause, StopCause::kTorqueLimit);
  EXPECT_EQ(f.sup.reason().joint, 5);
  EXPECT_TRUE(has(f.text(),
                  "cycle 2: torque beyond limit on joint 6 (node 6 on can1): 1.545 Nm > "
                  "1.5 Nm"))
      << f.text();
}

TEST(Supervisor, NonFiniteValueIsAnImmediateStop) {
  Fixture f;
  auto j = quiet_joints();
  j[1].velocity_rad_s = std::numeric_limits<double>::quiet_NaN();
  f.sup.check_control(3, j);
  ASSERT_EQ(f.sup.reason().cause, StopCause::kNonFinite);
  EXPECT_EQ(f.sup.reason().joint, 1);
  EXPECT_EQ(f.sup.reason().category(), StopCategory::kImmediate);
  EXPECT_TRUE(has(f.text(), "cycle 3: non-finite value in the control law on joint 2")) << f.text();
}

TEST(Supervisor, OverrunsBelowTheLimitAreSurvivedTheLimitStops) {
  Fixture f;
  const std::uint32_t n = f.sup.options().max_consecutive_overruns;
  ASSERT_EQ(n, 10U);
  for (std::uint64_t c = 0; c < n; ++c) f.sup.check_overruns(c, c);
  EXPECT_FALSE(f.sup.stopped()) << f.text();
  f.sup.check_overruns(50, n);
  ASSERT_EQ(f.sup.reason().cause, StopCause::kOverruns);
  EXPECT_EQ(f.sup.reason().category(), StopCategory::kControlled);
  EXPECT_EQ(f.text(),
            "cycle 50: consecutive overruns: 10 in a row (limit 10) — controlled halt "
            "(hold position, then disable operation)");
  // A custom limit; 0 switches the check off.
  rt::SupervisorOptions o;
  o.max_consecutive_overruns = 3;
  rt::Supervisor s3(f.cfg, o);
  s3.check_overruns(1, 2);
  EXPECT_FALSE(s3.stopped());
  s3.check_overruns(2, 3);
  EXPECT_TRUE(s3.stopped());
  o.max_consecutive_overruns = 0;
  rt::Supervisor s0(f.cfg, o);
  s0.check_overruns(1, 1'000'000);
  EXPECT_FALSE(s0.stopped());
}

TEST(Supervisor, OperatorStopAndEnableTimeoutMessages) {
  Fixture f;
  f.sup.trip({StopCause::kOperator, rt::kNoJoint, 0, 2.0, 0, 77});
  EXPECT_EQ(f.sup.reason().category(), StopCategory::kControlled);
  EXPECT_EQ(f.text(),
            "cycle 77: operator stop: signal 2 — controlled halt (hold position, then "
            "disable operation)");
  rt::Supervisor s(f.cfg);
  s.trip({StopCause::kEnableTimeout, 2, 0, 0x0231, 2000, 2001});
  EXPECT_EQ(s.reason().category(), StopCategory::kImmediate);
  EXPECT_EQ(rt::describe(s.reason(), f.cfg),
            "cycle 2001: drive not enabled in time on joint 3 (node 3 on can0): statusword 0x0231 "
            "after 2000 cycles — immediate stop (zero torque, quick stop)");
}

TEST(Supervisor, TheFirstCauseIsLatchedLaterOnesOnlyCount) {
  Fixture f;
  auto j = quiet_joints();
  j[0].reference_rad = 10.0;  // following error on j1
  j[2].velocity_rad_s = 1e4;  // and velocity on j3 in the same cycle: j1 is checked first
  f.sup.check_control(20, j);
  ASSERT_EQ(f.sup.reason().cause, StopCause::kFollowingError);
  EXPECT_EQ(f.sup.reason().joint, 0);
  EXPECT_EQ(f.sup.later_causes(), 1U);
  // An immediate cause later does not replace the reason (it is counted, and escalates).
  f.bus.push(drivers::make_error_frame(drivers::kErrBusOff, 0, 0, 0), 0);
  feed_all(f.bus, f.cfg);
  f.bus_cycle(21);
  EXPECT_EQ(f.sup.reason().cause, StopCause::kFollowingError);
  EXPECT_EQ(f.sup.reason().cycle, 20U);
  EXPECT_EQ(f.sup.later_causes(), 2U);
  EXPECT_EQ(f.sup.escalation().cause, StopCause::kBusOff);
  EXPECT_EQ(f.sup.escalation().cycle, 21U);
  f.sup.trip({StopCause::kOperator, rt::kNoJoint, 0, 0, 0, 22});
  EXPECT_EQ(f.sup.reason().cause, StopCause::kFollowingError);
  EXPECT_EQ(f.sup.escalation().cause, StopCause::kBusOff);
  EXPECT_EQ(f.sup.later_causes(), 3U);
}

TEST(Supervisor, ControlledFirstThenControlledLaterDoesNotEscalate) {
  Fixture f;
  f.sup.trip({StopCause::kOperator, rt::kNoJoint, 0, 0, 0, 1});
  f.sup.check_overruns(2, 100);
  EXPECT_EQ(f.sup.escalation().cause, StopCause::kNone);
  // An immediate first cause has nothing to escalate to.
  rt::Supervisor s(f.cfg);
  s.trip({StopCause::kEmcy, 0, 0, 0x2310, 3, 1});
  s.trip({StopCause::kBusOff, rt::kNoJoint, 0, 0x40, 0, 2});
  EXPECT_EQ(s.escalation().cause, StopCause::kNone);
}

TEST(Supervisor, MeasuredPositionBeyondTheJointRangeIsAControlledHalt) {
  Fixture f;
  auto j = quiet_joints();
  // Joint 2: range [-1.5708, 2.7925] rad load side, gear 120; measured 2.80 rad load side.
  j[1].position_rad = 2.80 * 120;
  j[1].reference_rad = j[1].position_rad;
  f.sup.check_control(31, j);
  ASSERT_EQ(f.sup.reason().cause, StopCause::kPositionLimit) << f.text();
  EXPECT_EQ(f.sup.reason().category(), StopCategory::kControlled);
  EXPECT_EQ(f.sup.reason().joint, 1);
  EXPECT_NEAR(f.sup.reason().value, 2.80, 1e-12);
  EXPECT_EQ(f.sup.reason().limit, 2.7925);
  rt::Supervisor s(f.cfg);
  j[1].position_rad = -1.58 * 120;
  j[1].reference_rad = j[1].position_rad;
  s.check_control(32, j);
  EXPECT_EQ(s.reason().cause, StopCause::kPositionLimit);
  EXPECT_EQ(s.reason().limit, -1.5708);
}

TEST(Supervisor, SaturationForTooManyCyclesInARow) {
  rt::SupervisorOptions o;
  o.max_saturated_cycles = 4;
  const auto cfg = default_config();
  rt::Supervisor s(cfg, o);
  auto j = quiet_joints();
  j[4].saturated = true;
  for (std::uint64_t c = 0; c < 4; ++c) s.check_control(c, j);
  EXPECT_FALSE(s.stopped());
  j[4].saturated = false;  // one cycle off the clamp resets the count
  s.check_control(4, j);
  j[4].saturated = true;
  for (std::uint64_t c = 5; c < 10; ++c) s.check_control(c, j);
  ASSERT_EQ(s.reason().cause, StopCause::kSaturation);
  EXPECT_EQ(s.reason().cycle, 9U);
  EXPECT_EQ(s.reason().joint, 4);
}

TEST(Supervisor, WhileHaltingOnlyHoldingIsJudgedAndAnyCauseEscalates) {
  Fixture f;
  f.sup.trip({StopCause::kOperator, rt::kNoJoint, 0, 0, 0, 1});
  f.sup.set_halting(true);
  auto j = quiet_joints();
  j[0].velocity_rad_s = 1e4;  // the robot still decelerating: not a cause during the halt
  f.sup.check_control(2, j);
  EXPECT_FALSE(f.sup.escalation().stopped());
  j[0].reference_rad = 10.0;  // the hold lost: following error against the held position
  f.sup.check_control(3, j);
  EXPECT_EQ(f.sup.escalation().cause, StopCause::kFollowingError);
}

// The controller's phase graph (controller.hpp), edge by edge.
TEST(PhaseGraph, EveryEdgeAsDocumented) {
  using rt::next_phase;
  using rt::Phase;
  using rt::PhaseInputs;
  const PhaseInputs none{};
  PhaseInputs done = none;
  done.phase_done = true;
  PhaseInputs controlled = none;
  controlled.stop = StopCategory::kControlled;
  PhaseInputs immediate = none;
  immediate.stop = StopCategory::kImmediate;
  PhaseInputs escalated = controlled;
  escalated.escalated = true;
  PhaseInputs enabled = none;
  enabled.all_enabled = true;
  PhaseInputs timeout = none;
  timeout.phase_timeout = true;
  // Enabling: nothing holds yet, so any stop is the drives' own quick stop.
  EXPECT_EQ(next_phase(Phase::kEnabling, none), Phase::kEnabling);
  EXPECT_EQ(next_phase(Phase::kEnabling, enabled), Phase::kSettling);
  EXPECT_EQ(next_phase(Phase::kEnabling, controlled), Phase::kQuickStop);
  EXPECT_EQ(next_phase(Phase::kEnabling, immediate), Phase::kQuickStop);
  // Settling → playing → holding → disable operation, each when its time or table is over.
  EXPECT_EQ(next_phase(Phase::kSettling, none), Phase::kSettling);
  EXPECT_EQ(next_phase(Phase::kSettling, done), Phase::kPlaying);
  EXPECT_EQ(next_phase(Phase::kPlaying, done), Phase::kHolding);
  EXPECT_EQ(next_phase(Phase::kHolding, done), Phase::kDisableOperation);
  for (const Phase p : {Phase::kSettling, Phase::kPlaying, Phase::kHolding}) {
    EXPECT_EQ(next_phase(p, controlled), Phase::kHalting) << rt::to_string(p);
    EXPECT_EQ(next_phase(p, immediate), Phase::kQuickStop) << rt::to_string(p);
  }
  // The halt: held for its time, cut short by an escalation; a controlled stop alone stays.
  EXPECT_EQ(next_phase(Phase::kHalting, controlled), Phase::kHalting);
  EXPECT_EQ(next_phase(Phase::kHalting, escalated), Phase::kQuickStop);
  PhaseInputs halt_over = controlled;
  halt_over.phase_done = true;
  EXPECT_EQ(next_phase(Phase::kHalting, halt_over), Phase::kDisableOperation);
  // Disable operation: done when the drives are down; an immediate cause makes it a quick stop.
  EXPECT_EQ(next_phase(Phase::kDisableOperation, controlled), Phase::kDisableOperation);
  EXPECT_EQ(next_phase(Phase::kDisableOperation, done), Phase::kDisabling);
  EXPECT_EQ(next_phase(Phase::kDisableOperation, escalated), Phase::kQuickStop);
  EXPECT_EQ(next_phase(Phase::kDisableOperation, immediate), Phase::kQuickStop);
  // The way down never goes back up.
  EXPECT_EQ(next_phase(Phase::kQuickStop, immediate), Phase::kQuickStop);
  EXPECT_EQ(next_phase(Phase::kQuickStop, done), Phase::kDisabling);
  EXPECT_EQ(next_phase(Phase::kQuickStop, timeout), Phase::kDisabling);
  EXPECT_EQ(next_phase(Phase::kDisabling, done), Phase::kDone);
  EXPECT_EQ(next_phase(Phase::kDisabling, timeout), Phase::kDone);
  EXPECT_EQ(next_phase(Phase::kDone, immediate), Phase::kDone);
  EXPECT_EQ(next_phase(Phase::kQuickStop, enabled), Phase::kQuickStop);
}

}  // namespace
