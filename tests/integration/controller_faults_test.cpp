// The fault matrix: the real controller against the virtual robot in lockstep, with a fault
// injected mid-run (or in another phase): each stop cause ends with the expected cause and stop
// category within the stated cycles, the drives end in switch on disabled (a faulted drive in
// fault — never left enabled), NMT stop went out on every bus and the stop is reported. Faults
// the controller cannot see because it is gone (killed, hung) end with the drives stopping
// themselves on the master heartbeat they no longer get (0x1016 → 0x6007). docs/deployment.md
// lists the same table as the user's contract. The loop is written out (as study/src/lockstep.cpp) so that faults can
// be injected between cycles; error frames, which a SimPort cannot send, come from a CanBus
// decorator in front of the controller's port.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <deque>
#include <functional>
#include <memory>
#include <numbers>
#include <string>
#include <vector>

#include "ilcan/config/robot_config.hpp"
#include "ilcan/control/tables.hpp"
#include "ilcan/drivers/canopen.hpp"
#include "ilcan/drivers/error_frame.hpp"
#include "ilcan/drivers/sdo_runner.hpp"
#include "ilcan/model/dynamics.hpp"
#include "ilcan/model/robot_model.hpp"
#include "ilcan/rt/controller.hpp"
#include "ilcan/rt/device_boot.hpp"
#include "ilcan/sim/device_rig.hpp"
#include "ilcan/sim/robot_physics.hpp"
#include "forwarding_bus.hpp"

using namespace ilcan;
namespace co = drivers::canopen;
using rt::Phase;
using rt::StopCategory;
using rt::StopCause;

namespace {

constexpr std::int64_t kPeriod = 1'000'000;  // [ns]
constexpr std::uint64_t kFaultCycle = 500;   // the table plays from ~cycle 210 on

config::RobotConfig default_config() {
  return config::load_robot_config(std::string(ILCAN_SOURCE_DIR) + "/config/default.yaml");
}

// A gravity-compensated joint move (as tests/integration/lockstep_run_test.cpp): q_l(t) =
// q_home + a·(1 − cos(π t/T_m))/2 on every joint; motor reference N (q_l + K⁻¹ G(q_l)),
// feedforward G(q_l)/N.
control::Tables joint_move(const config::RobotConfig& cfg, double amplitude_rad, double move_s,
                           std::size_t samples) {
  control::TablesHeader h;
  h.robot = cfg.robot;
  h.trajectory = "joint-move";
  h.sample_period_s = static_cast<double>(cfg.control_period_us) * 1e-6;
  h.joints = cfg.joints.size();
  h.samples = samples;
  control::Tables t = control::Tables::zeros(h);
  const model::RobotModel m = model::RobotModel::from_config(cfg);
  model::ModelWorkspace ws(m);
  for (std::size_t j = 0; j < samples; ++j) {
    const double ts = std::min(static_cast<double>(j) * h.sample_period_s, move_s);
    const double s = 0.5 * (1.0 - std::cos(std::numbers::pi * ts / move_s));
    const model::JointVector q =
        sim::home_posture() + model::JointVector::Constant(amplitude_rad * s);
    const model::JointVector G = model::gravity_torque(m, ws, q);
    for (std::size_t i = 0; i < h.joints; ++i) {
      const auto& jc = cfg.joints[i];
      const int ii = static_cast<int>(i);
      t.reference_rad[t.at(j, i)] = jc.gear_ratio * (q(ii) + G(ii) / jc.elastic.stiffness);
      t.feedforward_Nm[t.at(j, i)] = G(ii) / jc.gear_ratio;
    }
  }
  return t;
}

// In front of the controller's port: injects frames into receive() (error frames), drops
// received frames a filter names, and records the NMT commands the controller sends.
class FaultBus final : public test::ForwardingBus {
 public:
  using ForwardingBus::ForwardingBus;
  drivers::SendResult send(std::size_t iface,
                           std::span<const drivers::CanFrame> frames) noexcept override {
    for (const auto& f : frames)
      if (f.id == co::kNmtId && f.len == 2) nmt.push_back({iface, f.data[0], f.data[1]});
    if (iface < sent.size()) sent[iface] += frames.size();
    if (iface < refuse.size() && refuse[iface] != drivers::BusStatus::kOk)
      return {0, refuse[iface]};
    return inner_.send(iface, frames);
  }
  std::size_t receive(std::span<drivers::RxFrame> out) noexcept override {
    std::size_t n = 0;
    while (n < out.size() && !inject_.empty()) {
      out[n++] = inject_.front();
      inject_.pop_front();
    }
    while (n < out.size()) {
      const std::size_t got = inner_.receive(out.subspan(n, 1));
      if (got == 0) break;
      if (drop && drop(out[n])) {
        ++dropped;
        continue;
      }
      if (mutate) mutate(out[n]);
      ++n;
    }
    return n;
  }
  void inject(const drivers::CanFrame& f, std::uint8_t iface) {
    drivers::RxFrame r;
    r.frame = f;
    r.iface = iface;
    inject_.push_back(r);
  }

  struct Nmt {
    std::size_t iface;
    std::uint8_t command;
    std::uint8_t node;
  };
  std::vector<Nmt> nmt;
  std::function<bool(const drivers::RxFrame&)> drop;
  std::function<void(drivers::RxFrame&)> mutate;  //!< changes a received frame in place
  //! Interfaces whose sends are refused with this status (kOk: none).
  std::array<drivers::BusStatus, 8> refuse{};
  std::array<std::uint64_t, 8> sent{};  //!< frames handed to send() per interface
  std::uint64_t dropped = 0;

 private:
  std::deque<drivers::RxFrame> inject_;
};

sim::RigOptions rig_options() {
  sim::RigOptions ro;
  ro.physics = sim::PhysicsOptions{};
  ro.physics->seed = 5;
  ro.physics->initial_q_l = sim::home_posture();
  return ro;
}

// One lockstep run with a hook between cycles.
struct FaultRun {
  config::RobotConfig cfg;
  control::Tables tables;
  sim::DeviceRig rig;
  FaultBus bus;
  std::unique_ptr<rt::Controller> ctl;
  std::int64_t t = 0;
  std::vector<Phase> phases;  // phase after every cycle
  std::uint64_t stop_seen_at = 0;

  explicit FaultRun(config::RobotConfig c, control::Tables tb, rt::ControllerOptions o = {})
      : cfg(std::move(c)), tables(std::move(tb)), rig(cfg, rig_options()), bus(rig.controller()) {
    co::SdoRunner runner(rig.controller(), co::sim_clock(rig.network(), [this](std::int64_t) {
                           rig.step_devices();
                         }));
    rt::boot_devices(runner, cfg);
    ctl = std::make_unique<rt::Controller>(cfg, tables, bus, std::vector<std::size_t>{}, o);
    t = rig.network().now_ns();
    ctl->activate(t);
  }

  // Cycles until done (or max); hook(cycle) runs before each cycle.
  void run(const std::function<void(std::uint64_t)>& hook, std::uint64_t max_cycles = 6000) {
    while (!ctl->done() && ctl->cycles() < max_cycles) {
      hook(ctl->cycles());
      t += kPeriod;
      rig.run_until(t);
      const rt::CycleInfo info = ctl->cycle(t);
      phases.push_back(info.phase);
      if (ctl->reason().stopped() && stop_seen_at == 0) stop_seen_at = info.cycle;
    }
    rig.run_until(t + 5 * kPeriod);  // NMT stop reaches the devices
  }

  std::uint64_t cycles_in(Phase p) const {
    std::uint64_t n = 0;
    for (const Phase q : phases) n += q == p ? 1 : 0;
    return n;
  }
};

// Everything every stop must show. faulted: joints allowed to end in fault.
void expect_safe_stop(FaultRun& r, StopCause cause, StopCategory category,
                      std::vector<std::size_t> faulted = {}) {
  SCOPED_TRACE(rt::describe(r.ctl->reason(), r.cfg));
  ASSERT_TRUE(r.ctl->done()) << "phase " << rt::to_string(r.ctl->phase());
  EXPECT_FALSE(r.ctl->completed());
  EXPECT_EQ(r.ctl->reason().cause, cause) << rt::to_string(r.ctl->reason().cause);
  EXPECT_EQ(r.ctl->reason().category(), category);
  // The stop is reported: a message naming the cause and the kind of stop.
  const std::string text = rt::describe(r.ctl->reason(), r.cfg);
  EXPECT_NE(text.find(std::string(rt::to_string(cause))), std::string::npos) << text;
  EXPECT_NE(text.find(std::string(rt::to_string(category))), std::string::npos) << text;
  EXPECT_NE(text.find("cycle " + std::to_string(r.ctl->reason().cycle)), std::string::npos);
  // Controlled: the halt ran (hold position), then operation was disabled (no quick stop
  // unless the halt escalated); immediate: no halt, a quick stop.
  if (category == StopCategory::kControlled) {
    EXPECT_GT(r.cycles_in(Phase::kHalting), 0U);
    if (!r.ctl->supervisor().escalation().stopped()) {
      EXPECT_GT(r.cycles_in(Phase::kDisableOperation), 0U);
      EXPECT_EQ(r.cycles_in(Phase::kQuickStop), 0U);
    }
  } else {
    EXPECT_EQ(r.cycles_in(Phase::kHalting), 0U);
    EXPECT_GT(r.cycles_in(Phase::kQuickStop), 0U);
  }
  EXPECT_GT(r.cycles_in(Phase::kDisabling), 0U);
  for (std::size_t j = 0; j < r.rig.drive_count(); ++j) {
    const co::DriveState s = r.rig.drive(j).state();
    const bool may_fault = std::find(faulted.begin(), faulted.end(), j) != faulted.end();
    if (may_fault) {
      EXPECT_TRUE(s == co::DriveState::kFault || s == co::DriveState::kSwitchOnDisabled)
          << "joint " << j << ": " << co::to_string(s);
    } else {
      EXPECT_EQ(s, co::DriveState::kSwitchOnDisabled)
          << "joint " << j << ": " << co::to_string(s) << ", error code 0x" << std::hex
          << r.rig.drive(j).error_code() << std::dec;
    }
    EXPECT_EQ(r.rig.drive(j).torque_Nm(), 0.0) << j;
    EXPECT_EQ(r.rig.drive(j).nmt_state(), co::NmtState::kStopped) << j;
  }
  // NMT stop (all nodes) once on every bus, as the last thing sent.
  std::vector<std::size_t> ifaces;
  for (const auto& n : r.bus.nmt)
    if (n.command == static_cast<std::uint8_t>(co::NmtCommand::kStop) && n.node == 0)
      ifaces.push_back(n.iface);
  EXPECT_EQ(ifaces, (std::vector<std::size_t>{0, 1, 2}));
}

control::Tables default_move(const config::RobotConfig& cfg) {
  return joint_move(cfg, 0.1, 0.8, 1200);
}

TEST(ControllerFaults, WithoutAFaultTheRunCompletes) {
  FaultRun r(default_config(), default_move(default_config()));
  r.run([](std::uint64_t) {});
  ASSERT_TRUE(r.ctl->done());
  EXPECT_TRUE(r.ctl->completed()) << rt::describe(r.ctl->reason(), r.cfg);
  EXPECT_EQ(r.ctl->reason().cause, StopCause::kNone);
  EXPECT_GT(r.ctl->play_start_cycle(), 0);
  EXPECT_LT(static_cast<std::uint64_t>(r.ctl->play_start_cycle()), kFaultCycle - 100);
  for (std::size_t j = 0; j < 6; ++j)
    EXPECT_EQ(r.rig.drive(j).state(), co::DriveState::kSwitchOnDisabled) << j;
  // The normal end: hold, disable operation (0x07), disable voltage; never a quick stop.
  EXPECT_GT(r.cycles_in(Phase::kDisableOperation), 0U);
  EXPECT_EQ(r.cycles_in(Phase::kQuickStop), 0U);
  EXPECT_EQ(r.cycles_in(Phase::kHalting), 0U);
}

TEST(ControllerFaults, MutedDriveIsFeedbackMissing) {
  FaultRun r(default_config(), default_move(default_config()));
  r.run([&](std::uint64_t k) {
    if (k == kFaultCycle) r.rig.drive(2).comm_faults().mute = true;
  });
  expect_safe_stop(r, StopCause::kFeedbackMissing, StopCategory::kImmediate);
  EXPECT_EQ(r.ctl->reason().joint, 2);
  EXPECT_LE(r.ctl->reason().cycle, kFaultCycle + 6);
  // A drive that cannot be heard is not waited for in the quick stop (it got the command).
  EXPECT_LT(r.cycles_in(Phase::kQuickStop), 50U) << "the timeout is 1000 cycles";
}

// The controller NMT-starts the nodes in its cycle 0. A real drive may take a few ms from
// pre-operational to its first TPDO: that is waited for (first_feedback_cycles, 100), not a
// "feedback missing" after feedback_timeout_cycles (3) as for a drive already heard from.
TEST(ControllerFaults, ADriveSlowToSendItsFirstTpdoIsWaitedFor) {
  FaultRun r(default_config(), default_move(default_config()));
  r.rig.drive(3).comm_faults().mute = true;  // started, enabled on command, but silent
  r.run([&](std::uint64_t k) {
    if (k == 20) r.rig.drive(3).comm_faults().mute = false;
  });
  EXPECT_TRUE(r.ctl->completed()) << rt::describe(r.ctl->reason(), r.cfg);
  EXPECT_EQ(r.ctl->reason().cause, StopCause::kNone);
}

// ... but not for ever: a drive never heard from stops the start after the first wait.
TEST(ControllerFaults, ADriveNeverHeardFromStopsTheStart) {
  FaultRun r(default_config(), default_move(default_config()));
  r.rig.drive(3).comm_faults().mute = true;
  r.run([&](std::uint64_t) {});
  expect_safe_stop(r, StopCause::kFeedbackMissing, StopCategory::kImmediate);
  EXPECT_EQ(r.ctl->reason().joint, 3);
  EXPECT_EQ(r.ctl->reason().limit, 100.0);
  EXPECT_LE(r.ctl->reason().cycle, 105U);
  EXPECT_GE(r.ctl->reason().cycle, 99U);
}

TEST(ControllerFaults, HeartbeatLoss) {
  FaultRun r(default_config(), default_move(default_config()));
  r.run([&](std::uint64_t k) {
    if (k == kFaultCycle) r.rig.drive(3).comm_faults().heartbeat_silent = true;
  });
  expect_safe_stop(r, StopCause::kHeartbeatLost, StopCategory::kImmediate);
  EXPECT_EQ(r.ctl->reason().joint, 3);
  EXPECT_GE(r.ctl->reason().value, 300.0);  // silent for at least the consumer time [ms]
}

// A heartbeat that stops shortly before the final hold ends (less than the consumer time
// before): the hold is not the normal end until every device has been heard after it, so the
// loss is found while the drives still hold the arm, not after a "completed" run.
TEST(ControllerFaults, HeartbeatLossJustBeforeTheEnd) {
  FaultRun r(default_config(), default_move(default_config()));
  const rt::ControllerOptions o;
  std::uint64_t hold_start = 0;
  r.run([&](std::uint64_t k) {
    if (hold_start == 0 && r.ctl->phase() == Phase::kHolding) hold_start = k;
    if (hold_start != 0 && k == hold_start + o.final_hold_cycles - 50)
      r.rig.drive(3).comm_faults().heartbeat_silent = true;
  });
  ASSERT_NE(hold_start, 0U);
  expect_safe_stop(r, StopCause::kHeartbeatLost, StopCategory::kImmediate);
  EXPECT_EQ(r.ctl->reason().joint, 3);
  EXPECT_GT(r.ctl->reason().cycle, hold_start + o.final_hold_cycles);  // found after the hold
}

// With every heartbeat going, the end waits at most a heartbeat period past the hold.
TEST(ControllerFaults, TheNormalEndWaitsForOneHeartbeatOfEachDevice) {
  FaultRun r(default_config(), default_move(default_config()));
  r.run([&](std::uint64_t) {});
  ASSERT_TRUE(r.ctl->completed()) << rt::describe(r.ctl->reason(), r.cfg);
  const rt::ControllerOptions o;
  EXPECT_GE(r.cycles_in(Phase::kHolding), o.final_hold_cycles);
  EXPECT_LE(r.cycles_in(Phase::kHolding), o.final_hold_cycles + 110);  // heartbeat 100 ms
}

// Faults in the last phase of a normal end (disable voltage): the run is not "completed".
// (The stop phases skipped the bus events and took a drive in fault as disabled.)
TEST(ControllerFaults, ADriveFaultDuringTheFinalDisableIsNotACompletedRun) {
  FaultRun r(default_config(), default_move(default_config()));
  bool done = false;
  r.run([&](std::uint64_t) {
    if (!done && r.ctl->phase() == Phase::kDisabling) {
      r.rig.drive(2).inject_fault(0x7121);
      done = true;
    }
  });
  ASSERT_TRUE(done);
  ASSERT_TRUE(r.ctl->done());
  EXPECT_FALSE(r.ctl->completed());
  EXPECT_EQ(r.ctl->reason().cause, StopCause::kEmcy) << rt::describe(r.ctl->reason(), r.cfg);
  EXPECT_EQ(r.ctl->reason().joint, 2);
}

// The same with the EMCY lost: the drive's fault statusword at the end names it.
TEST(ControllerFaults, ADriveInFaultAtTheEndIsNamedWithoutItsEmcy) {
  FaultRun r(default_config(), default_move(default_config()));
  r.bus.drop = [](const drivers::RxFrame& f) { return f.frame.id == 0x080 + 3; };
  bool done = false;
  r.run([&](std::uint64_t) {
    if (!done && r.ctl->phase() == Phase::kDisabling) {
      r.rig.drive(2).inject_fault(0x7121);
      done = true;
    }
  });
  ASSERT_TRUE(done);
  EXPECT_FALSE(r.ctl->completed());
  EXPECT_EQ(r.ctl->reason().cause, StopCause::kEndState) << rt::describe(r.ctl->reason(), r.cfg);
  EXPECT_EQ(r.ctl->reason().joint, 2);
  const std::string text = rt::describe(r.ctl->reason(), r.cfg);
  EXPECT_NE(text.find("fault"), std::string::npos) << text;
}

// A bus-off in the final disable: the drives there stop on the master heartbeat; not completed.
TEST(ControllerFaults, ABusOffDuringTheFinalDisableIsNotACompletedRun) {
  FaultRun r(default_config(), default_move(default_config()));
  bool done = false;
  r.run([&](std::uint64_t) {
    if (!done && r.ctl->phase() == Phase::kDisabling) {
      r.bus.inject(drivers::make_error_frame(drivers::kErrBusOff, 0, 0, 0), 1);
      done = true;
    }
  });
  ASSERT_TRUE(done);
  EXPECT_FALSE(r.ctl->completed());
  EXPECT_EQ(r.ctl->reason().cause, StopCause::kBusOff) << rt::describe(r.ctl->reason(), r.cfg);
}

TEST(ControllerFaults, DriveFaultWithEmcy) {
  FaultRun r(default_config(), default_move(default_config()));
  r.run([&](std::uint64_t k) {
    if (k == kFaultCycle) r.rig.drive(0).inject_fault(0x2310);
  });
  expect_safe_stop(r, StopCause::kEmcy, StopCategory::kImmediate, {0});
  EXPECT_EQ(r.ctl->reason().joint, 0);
  EXPECT_EQ(r.ctl->reason().value, 0x2310);
  EXPECT_EQ(r.rig.drive(0).state(), co::DriveState::kFault);  // a fault is not reset by the stop
}

TEST(ControllerFaults, EmcyWarningWithoutStateChange) {
  FaultRun r(default_config(), default_move(default_config()));
  r.run([&](std::uint64_t k) {
    if (k == kFaultCycle) r.rig.drive(5).raise_emcy(0x4210);  // excess temperature, warning
  });
  // The drive still follows: a controlled halt, not a drop of the arm.
  expect_safe_stop(r, StopCause::kEmcyWarning, StopCategory::kControlled);
  EXPECT_EQ(r.ctl->reason().joint, 5);
  EXPECT_EQ(r.ctl->reason().value, 0x4210);
}

TEST(ControllerFaults, DriveLeavingOperationEnabledByItself) {
  // The drive loses its DC link: it drops to switch on disabled. Its EMCY (0x3220) is lost on
  // the way (filtered), so only the statusword tells.
  FaultRun r(default_config(), default_move(default_config()));
  r.bus.drop = [](const drivers::RxFrame& f) { return f.frame.id == 0x080 + 5; };
  r.run([&](std::uint64_t k) {
    if (k == kFaultCycle) r.rig.drive(4).set_main_voltage(false);
  });
  expect_safe_stop(r, StopCause::kDriveLeftOperation, StopCategory::kImmediate);
  EXPECT_EQ(r.ctl->reason().joint, 4);
  EXPECT_EQ(co::decode_statusword(static_cast<std::uint16_t>(r.ctl->reason().value)),
            co::DriveState::kSwitchOnDisabled);
  EXPECT_GT(r.bus.dropped, 0U);
}

TEST(ControllerFaults, DriveLosingItsDcLinkReportsTheEmcyFirst) {
  FaultRun r(default_config(), default_move(default_config()));
  r.run([&](std::uint64_t k) {
    if (k == kFaultCycle) r.rig.drive(4).set_main_voltage(false);
  });
  expect_safe_stop(r, StopCause::kEmcy, StopCategory::kImmediate);
  EXPECT_EQ(r.ctl->reason().value, 0x3220);
}

// Bus-off: the controller is off can1 (the emulated bus itself keeps working, as a real one does
// for the drives after our controller's restart-ms restart). Nothing more is sent on can1, so
// its drives stop themselves on the master heartbeat (0x1016 → 0x6007 fault, EMCY 0x8130)
// whatever the restart brings back; the drives on can0 and can2 get the normal quick stop,
// disable voltage and NMT stop, and the stop phases do not wait for the unreachable ones.
TEST(ControllerFaults, BusOffLosesTheBusAndStopsTheOthersNormally) {
  FaultRun r(default_config(), default_move(default_config()));
  std::uint64_t sent_on_1 = 0;
  r.run([&](std::uint64_t k) {
    if (k == kFaultCycle) {
      r.bus.inject(drivers::make_error_frame(drivers::kErrBusOff, 0, 0, 0), 1);
      sent_on_1 = r.bus.sent[1];
    }
  });
  SCOPED_TRACE(rt::describe(r.ctl->reason(), r.cfg));
  ASSERT_TRUE(r.ctl->done());
  EXPECT_EQ(r.ctl->reason().cause, StopCause::kBusOff);
  EXPECT_EQ(r.ctl->reason().category(), StopCategory::kImmediate);
  EXPECT_EQ(r.ctl->reason().bus, 1);
  EXPECT_EQ(r.ctl->reason().cycle, kFaultCycle);
  EXPECT_EQ(r.bus.sent[1], sent_on_1) << "frames sent on the bus-off bus after the error frame";
  EXPECT_TRUE(r.ctl->exchange().bus_lost(1));
  EXPECT_FALSE(r.ctl->exchange().bus_lost(0));
  // The stop phases judged only the reachable drives: no timeout wait for the lost ones.
  EXPECT_LT(r.cycles_in(Phase::kQuickStop) + r.cycles_in(Phase::kDisabling), 50U);
  std::vector<std::size_t> stops;
  for (const auto& n : r.bus.nmt)
    if (n.command == static_cast<std::uint8_t>(co::NmtCommand::kStop)) stops.push_back(n.iface);
  EXPECT_EQ(stops, (std::vector<std::size_t>{0, 2}));
  r.rig.run_until(r.t + 40 * kPeriod);
  for (std::size_t j = 0; j < 6; ++j) {
    const co::DriveState s = r.rig.drive(j).state();
    if (j >= 3) {
      EXPECT_EQ(s, co::DriveState::kFault) << j << ": " << co::to_string(s);
      EXPECT_EQ(r.rig.drive(j).error_code(), 0x8130) << j;
    } else {
      EXPECT_EQ(s, co::DriveState::kSwitchOnDisabled) << j << ": " << co::to_string(s);
      EXPECT_EQ(r.rig.drive(j).nmt_state(), co::NmtState::kStopped) << j;
    }
    EXPECT_EQ(r.rig.drive(j).torque_Nm(), 0.0) << j;
  }
  const std::string text = rt::describe(r.ctl->reason(), r.cfg);
  EXPECT_NE(text.find("unreachable on can1: j4 (node 4), j5 (node 5), j6 (node 6)"),
            std::string::npos)
      << text;
}

TEST(ControllerFaults, ErrorPassiveIsAControlledHalt) {
  FaultRun r(default_config(), default_move(default_config()));
  std::array<double, 6> q_at_stop{};
  std::uint64_t halt_seen = 0;
  r.run([&](std::uint64_t k) {
    if (k == kFaultCycle)
      r.bus.inject(drivers::make_error_frame(drivers::kErrCrtl | drivers::kErrCnt,
                                             drivers::kCtrlTxPassive, 128, 0),
                   0);
    if (k == kFaultCycle + 1)
      for (std::size_t j = 0; j < 6; ++j) q_at_stop[j] = r.ctl->position_rad(j);
    if (r.ctl->phase() == Phase::kHalting) {
      ++halt_seen;
      // Holding: the joints stay near where the halt began. Stopping from the move's ~0.19
      // rad/s with a 6 Hz position loop overshoots by ~v/ω ≈ 5 mrad (load side); a move that
      // went on would have covered ~60 mrad more.
      for (std::size_t j = 0; j < 6; ++j)
        EXPECT_NEAR((r.ctl->position_rad(j) - q_at_stop[j]) / r.cfg.joints[j].gear_ratio, 0.0,
                    0.012)
            << "joint " << j << " cycle " << k;
    }
  });
  expect_safe_stop(r, StopCause::kErrorPassive, StopCategory::kControlled);
  EXPECT_EQ(r.ctl->reason().bus, 0);
  EXPECT_GT(halt_seen, 50U);
}

TEST(ControllerFaults, FollowingErrorFromAReferenceJump) {
  const auto cfg = default_config();
  control::Tables t = default_move(cfg);
  // Joint 2's reference jumps by 4 rad (motor side; its limit is 3 rad) from sample 250 on.
  for (std::size_t j = 250; j < t.header.samples; ++j) t.reference_rad[t.at(j, 1)] += 4.0;
  FaultRun r(cfg, t);
  r.run([](std::uint64_t) {});
  expect_safe_stop(r, StopCause::kFollowingError, StopCategory::kControlled);
  EXPECT_EQ(r.ctl->reason().joint, 1);
  EXPECT_GT(r.ctl->reason().value, 3.0);
  EXPECT_EQ(r.ctl->reason().limit, 3.0);
  EXPECT_EQ(r.ctl->reason().cycle, static_cast<std::uint64_t>(r.ctl->play_start_cycle()) + 250);
}

TEST(ControllerFaults, VelocityLimit) {
  auto cfg = default_config();
  cfg.joints[0].limits.velocity_rad_s = 0.1;  // the move peaks at π·0.1/(2·0.8) = 0.196 rad/s
  FaultRun r(cfg, default_move(cfg));
  r.run([](std::uint64_t) {});
  expect_safe_stop(r, StopCause::kVelocityLimit, StopCategory::kControlled);
  EXPECT_EQ(r.ctl->reason().joint, 0);
  EXPECT_GT(r.ctl->reason().value, 0.1);
  EXPECT_LT(r.ctl->reason().value, 0.2);
}

TEST(ControllerFaults, ALostTpdoDoesNotDoubleTheVelocity) {
  // Limit 0.3 rad/s, peak 0.196: a velocity from two periods' motion over one period (0.39)
  // would trip it. Every 7th TPDO of joint 1 is lost on the way.
  auto cfg = default_config();
  cfg.joints[0].limits.velocity_rad_s = 0.3;
  FaultRun r(cfg, default_move(cfg));
  std::uint64_t n = 0;
  r.bus.drop = [&n](const drivers::RxFrame& f) {
    return f.frame.id == 0x181 && !f.tx_echo && (++n % 7) == 0;
  };
  r.run([](std::uint64_t) {});
  EXPECT_TRUE(r.ctl->completed()) << rt::describe(r.ctl->reason(), r.cfg);
  EXPECT_GT(r.bus.dropped, 100U);
}

TEST(ControllerFaults, ConsecutiveOverruns) {
  FaultRun r(default_config(), default_move(default_config()));
  bool stopped_before_limit = false;
  r.run([&](std::uint64_t k) {
    // 9 in a row survive, then a good cycle, then 10 in a row stop.
    if (k >= kFaultCycle && k < kFaultCycle + 9) r.ctl->note_overruns(k - kFaultCycle + 1);
    if (k == kFaultCycle + 9) {
      stopped_before_limit = r.ctl->reason().stopped();
      r.ctl->note_overruns(0);
    }
    if (k >= kFaultCycle + 20 && k < kFaultCycle + 30) r.ctl->note_overruns(k - kFaultCycle - 19);
  });
  EXPECT_FALSE(stopped_before_limit);
  expect_safe_stop(r, StopCause::kOverruns, StopCategory::kControlled);
  EXPECT_EQ(r.ctl->reason().value, 10.0);
}

TEST(ControllerFaults, OperatorStop) {
  FaultRun r(default_config(), default_move(default_config()));
  r.run([&](std::uint64_t k) {
    if (k == kFaultCycle) r.ctl->request_stop(15);
  });
  expect_safe_stop(r, StopCause::kOperator, StopCategory::kControlled);
  // The halt lasts halt_cycles (100) after the cycle it began in.
  EXPECT_GE(r.cycles_in(Phase::kHalting), 100U);
  EXPECT_LE(r.cycles_in(Phase::kHalting), 102U);
  EXPECT_EQ(r.ctl->reason().value, 15.0);
  EXPECT_EQ(r.ctl->reason().cycle, kFaultCycle);
  EXPECT_NE(rt::describe(r.ctl->reason(), r.cfg).find("signal 15"), std::string::npos);
}

TEST(ControllerFaults, OperatorStopWhileEnabling) {
  FaultRun r(default_config(), default_move(default_config()));
  r.run([&](std::uint64_t k) {
    if (k == 2) r.ctl->request_stop();
  });
  // Not yet enabled: nothing to hold, so quick stop straight away.
  ASSERT_TRUE(r.ctl->done());
  EXPECT_EQ(r.ctl->reason().cause, StopCause::kOperator);
  EXPECT_EQ(r.cycles_in(Phase::kHalting), 0U);
  for (std::size_t j = 0; j < 6; ++j)
    EXPECT_EQ(r.rig.drive(j).state(), co::DriveState::kSwitchOnDisabled)
        << j << ": error code 0x" << std::hex << r.rig.drive(j).error_code();
}

TEST(ControllerFaults, ImmediateCauseDuringAControlledHaltEndsTheHaltAtOnce) {
  rt::ControllerOptions o;
  o.halt_cycles = 1000;
  FaultRun r(default_config(), default_move(default_config()), o);
  std::uint64_t quick_stop_at = 0;
  r.run([&](std::uint64_t k) {
    if (k == kFaultCycle) r.ctl->request_stop();
    if (k == kFaultCycle + 50) r.rig.drive(1).inject_fault(0x2310);
    if (quick_stop_at == 0 && r.ctl->phase() == Phase::kQuickStop) quick_stop_at = k;
  });
  expect_safe_stop(r, StopCause::kOperator, StopCategory::kControlled, {1});
  EXPECT_EQ(r.ctl->supervisor().escalation().cause, StopCause::kEmcy);
  EXPECT_EQ(r.ctl->supervisor().escalation().joint, 1);
  EXPECT_LE(r.cycles_in(Phase::kHalting), 52U);
  ASSERT_GT(quick_stop_at, 0U);
  EXPECT_LT(quick_stop_at, kFaultCycle + 60) << "the halt went on after the drive fault";
}

// --- faults the controller sees ----------------------------------------------------------------

// A node that sends on the bus like another master would (cansend on the robot's bus).
drivers::SimPort& intruder(FaultRun& r) {
  drivers::SimPortConfig pc;
  pc.buses = r.rig.network().all_buses();
  return r.rig.network().attach(pc);
}

drivers::CanFrame nmt_stop_all() {
  drivers::CanFrame f;
  f.id = co::kNmtId;
  f.len = 2;
  f.data[0] = static_cast<std::uint8_t>(co::NmtCommand::kStop);
  f.data[1] = 0;
  return f;
}

TEST(ControllerFaults, ForeignNmtStopIsAnImmediateStopAndNoDriveStaysEnabled) {
  FaultRun r(default_config(), default_move(default_config()));
  drivers::SimPort& other = intruder(r);
  r.run([&](std::uint64_t k) {
    if (k == kFaultCycle) {
      // On can0: its three drives go NMT stopped (the master cannot reach them any more); the
      // others get the master's quick stop.
      const drivers::CanFrame f = nmt_stop_all();
      EXPECT_EQ(other.send(0, std::span(&f, 1)).sent, 1U);
    }
  });
  ASSERT_TRUE(r.ctl->done());
  EXPECT_EQ(r.ctl->reason().cause, StopCause::kForeignFrame) << rt::describe(r.ctl->reason(), r.cfg);
  EXPECT_EQ(r.ctl->reason().category(), StopCategory::kImmediate);
  EXPECT_LE(r.ctl->reason().cycle, kFaultCycle + 2);
  // The three drives on can0 left operational and took their own 0x6007 reaction (fault).
  for (std::size_t j = 0; j < 6; ++j) {
    const co::DriveState s = r.rig.drive(j).state();
    EXPECT_TRUE(s == co::DriveState::kSwitchOnDisabled || s == co::DriveState::kFault)
        << "joint " << j << ": " << co::to_string(s);
    EXPECT_EQ(r.rig.drive(j).torque_Nm(), 0.0) << j;
  }
}

TEST(ControllerFaults, ForeignSyncIsAnImmediateStop) {
  FaultRun r(default_config(), default_move(default_config()));
  drivers::SimPort& other = intruder(r);
  r.run([&](std::uint64_t k) {
    if (k == kFaultCycle) {
      drivers::CanFrame f;
      f.id = co::kSyncId;
      (void)other.send(1, std::span(&f, 1));
    }
  });
  expect_safe_stop(r, StopCause::kForeignFrame, StopCategory::kImmediate);
  EXPECT_EQ(r.ctl->reason().value, 0x080);
  EXPECT_EQ(r.ctl->reason().bus, 1);
  EXPECT_LE(r.ctl->reason().cycle, kFaultCycle + 2);
}

TEST(ControllerFaults, ForeignRpdoToOurDriveIsAnImmediateStop) {
  FaultRun r(default_config(), default_move(default_config()));
  r.run([&](std::uint64_t k) {
    if (k == kFaultCycle) r.bus.inject(co::encode_drive_rpdo1(2, {}), 0);  // not an echo
  });
  expect_safe_stop(r, StopCause::kForeignFrame, StopCategory::kImmediate);
  EXPECT_EQ(r.ctl->reason().value, 0x202);
  EXPECT_EQ(r.ctl->reason().cycle, kFaultCycle);
}

drivers::CanFrame heartbeat(std::uint8_t node, co::NmtState s) {
  drivers::CanFrame f;
  f.id = co::heartbeat_id(node);
  f.len = 1;
  f.data[0] = static_cast<std::uint8_t>(s);
  return f;
}

TEST(ControllerFaults, BootUpOfAConfiguredNodeIsAnImmediateStop) {
  FaultRun r(default_config(), default_move(default_config()));
  r.run([&](std::uint64_t k) {
    if (k == kFaultCycle) r.bus.inject(heartbeat(4, co::NmtState::kBootUp), 1);
  });
  expect_safe_stop(r, StopCause::kDeviceReset, StopCategory::kImmediate);
  EXPECT_EQ(r.ctl->reason().joint, 3);
  EXPECT_EQ(r.ctl->reason().cycle, kFaultCycle);
}

TEST(ControllerFaults, HeartbeatReportingPreOperationalIsAnImmediateStop) {
  FaultRun r(default_config(), default_move(default_config()));
  r.run([&](std::uint64_t k) {
    if (k == kFaultCycle) r.bus.inject(heartbeat(5, co::NmtState::kPreOperational), 1);
  });
  expect_safe_stop(r, StopCause::kNmtStateLost, StopCategory::kImmediate);
  EXPECT_EQ(r.ctl->reason().joint, 4);
}

TEST(ControllerFaults, InterfaceDownIsSeenInTheCycleItHappens) {
  FaultRun r(default_config(), default_move(default_config()));
  r.run([&](std::uint64_t k) {
    if (k == kFaultCycle) r.bus.refuse[1] = drivers::BusStatus::kDown;
  });
  SCOPED_TRACE(rt::describe(r.ctl->reason(), r.cfg));
  ASSERT_TRUE(r.ctl->done());
  EXPECT_EQ(r.ctl->reason().cause, StopCause::kBusDown);
  EXPECT_EQ(r.ctl->reason().bus, 1);
  EXPECT_EQ(r.ctl->reason().cycle, kFaultCycle);  // not "feedback missing" cycles later
  // The drives on can1 (joints 4-6) cannot hear the quick stop: they stop themselves on the
  // master heartbeat they no longer get; the others got the quick stop and NMT stop.
  r.rig.run_until(r.t + 40 * kPeriod);
  for (std::size_t j = 0; j < 6; ++j) {
    const co::DriveState s = r.rig.drive(j).state();
    if (j >= 3) {
      EXPECT_EQ(s, co::DriveState::kFault) << j << ": " << co::to_string(s);
      EXPECT_EQ(r.rig.drive(j).error_code(), 0x8130) << j;
    } else {
      EXPECT_EQ(s, co::DriveState::kSwitchOnDisabled) << j << ": " << co::to_string(s);
      EXPECT_EQ(r.rig.drive(j).nmt_state(), co::NmtState::kStopped) << j;
    }
    EXPECT_EQ(r.rig.drive(j).torque_Nm(), 0.0) << j;
  }
}

TEST(ControllerFaults, ThreeCyclesOfRefusedFramesAreAnImmediateStop) {
  FaultRun r(default_config(), default_move(default_config()));
  bool stopped_early = false;
  r.run([&](std::uint64_t k) {
    // Two cycles of ENOBUFS are survived (the next cycle sends again), then three in a row.
    if (k == kFaultCycle) r.bus.refuse[2] = drivers::BusStatus::kNoBuffers;
    if (k == kFaultCycle + 2) {
      stopped_early = r.ctl->reason().stopped();
      r.bus.refuse[2] = drivers::BusStatus::kOk;
    }
    if (k == kFaultCycle + 10) r.bus.refuse[2] = drivers::BusStatus::kNoBuffers;
  });
  EXPECT_FALSE(stopped_early);
  expect_safe_stop(r, StopCause::kTxRefused, StopCategory::kImmediate);
  EXPECT_EQ(r.ctl->reason().bus, 2);
  EXPECT_EQ(r.ctl->reason().cycle, kFaultCycle + 12);
}

TEST(ControllerFaults, EventListOverflowIsAnImmediateStop) {
  FaultRun r(default_config(), default_move(default_config()));
  r.run([&](std::uint64_t k) {
    if (k != kFaultCycle) return;
    for (int i = 0; i < 80; ++i) {  // TPDO1 of node 0x40, which nobody has: one event each
      drivers::CanFrame f;
      f.id = 0x1C0;
      f.len = 8;
      r.bus.inject(f, 0);
    }
  });
  expect_safe_stop(r, StopCause::kEventOverflow, StopCategory::kImmediate);
  EXPECT_EQ(r.ctl->reason().cycle, kFaultCycle);
  EXPECT_GT(r.ctl->reason().value, 0.0);
}

TEST(ControllerFaults, DriveLosingTheRemoteBitIsAnImmediateStop) {
  FaultRun r(default_config(), default_move(default_config()));
  bool on = false;
  r.bus.mutate = [&](drivers::RxFrame& f) {
    if (on && f.frame.id == 0x183 && !f.tx_echo) f.frame.data[1] &= 0xFD;  // clear bit 9
  };
  r.run([&](std::uint64_t k) { on = k >= kFaultCycle; });
  expect_safe_stop(r, StopCause::kStatusBits, StopCategory::kImmediate);
  EXPECT_EQ(r.ctl->reason().joint, 2);
  EXPECT_EQ(r.ctl->reason().limit, static_cast<double>(co::kSwRemote));
  EXPECT_EQ(r.ctl->reason().cycle, kFaultCycle);
}

TEST(ControllerFaults, DriveNotFollowingTheCommandIsAnImmediateStop) {
  FaultRun r(default_config(), default_move(default_config()));
  bool on = false;
  r.bus.mutate = [&](drivers::RxFrame& f) {
    if (on && f.frame.id == 0x186 && !f.tx_echo) f.frame.data[1] &= 0xEF;  // clear bit 12
  };
  r.run([&](std::uint64_t k) { on = k >= kFaultCycle; });
  expect_safe_stop(r, StopCause::kStatusBits, StopCategory::kImmediate);
  EXPECT_EQ(r.ctl->reason().joint, 5);
  EXPECT_EQ(r.ctl->reason().limit, static_cast<double>(co::kSwDriveFollows));
}

TEST(ControllerFaults, ImuLossIsAControlledHalt) {
  FaultRun r(default_config(), default_move(default_config()));
  ASSERT_NE(r.rig.imu(), nullptr);
  r.run([&](std::uint64_t k) {
    if (k == kFaultCycle) r.rig.imu()->comm_faults().mute = true;
  });
  expect_safe_stop(r, StopCause::kImuLost, StopCategory::kControlled);
  EXPECT_LE(r.ctl->reason().cycle, kFaultCycle + 5);
  // The IMU stays silent every cycle of the halt: that is the same cause, not a new one, so
  // the halt runs its time (it escalated to a quick stop one cycle in).
  EXPECT_FALSE(r.ctl->supervisor().escalation().stopped())
      << rt::describe(r.ctl->supervisor().escalation(), r.cfg);
  EXPECT_EQ(r.cycles_in(Phase::kQuickStop), 0U);
  EXPECT_GE(r.cycles_in(Phase::kHalting), rt::ControllerOptions{}.halt_cycles);
}

// The IMU keeps sending, but always the same sample (a frozen sensor: its counter stands).
// Before stop 26 a repeated counter was counted as a gap of 65535 samples and the run went on.
TEST(ControllerFaults, AFrozenImuIsAControlledHalt) {
  const auto cfg = default_config();
  ASSERT_TRUE(cfg.imu.has_value());
  const std::uint32_t accel_id = 0x180 + cfg.imu->node;
  FaultRun r(cfg, default_move(cfg));
  bool on = false;
  std::array<std::uint8_t, 8> frozen{};
  bool captured = false;
  r.bus.mutate = [&](drivers::RxFrame& f) {
    if (!on || f.frame.id != accel_id || f.tx_echo) return;
    if (!captured) {
      std::copy_n(f.frame.data.begin(), 8, frozen.begin());
      captured = true;
    }
    std::copy_n(frozen.begin(), 8, f.frame.data.begin());  // data and counter as then
  };
  r.run([&](std::uint64_t k) { on = k >= kFaultCycle; });
  expect_safe_stop(r, StopCause::kImuLost, StopCategory::kControlled);
  EXPECT_LE(r.ctl->reason().cycle, kFaultCycle + 6);
  EXPECT_GT(r.ctl->exchange().imu().repeats, 2U);
  const std::string text = rt::describe(r.ctl->reason(), r.cfg);
  EXPECT_NE(text.find("no new sample"), std::string::npos) << text;
}

TEST(ControllerFaults, DriveAtItsInternalLimitTooLongIsAControlledHalt) {
  // Joint 4's drive reports its internal limit (statusword bit 11: the target torque clamped by
  // 0x6072) from kFaultCycle on: the command is not what the robot gets.
  rt::ControllerOptions o;
  o.supervisor.max_saturated_cycles = 5;
  FaultRun r(default_config(), default_move(default_config()), o);
  bool on = false;
  r.bus.mutate = [&](drivers::RxFrame& f) {
    if (on && f.frame.id == 0x184 && !f.tx_echo) f.frame.data[1] |= 0x08;  // set bit 11
  };
  r.run([&](std::uint64_t k) { on = k >= kFaultCycle; });
  expect_safe_stop(r, StopCause::kSaturation, StopCategory::kControlled);
  EXPECT_EQ(r.ctl->reason().joint, 3);
  EXPECT_EQ(r.ctl->reason().cycle, kFaultCycle + 5);
}

TEST(ControllerFaults, StartFarFromTheTableIsRefusedBeforeAnythingIsEnabled) {
  const auto cfg = default_config();
  control::Tables t = default_move(cfg);
  // The table starts 1.5 x joint 3's start tolerance away from where the robot stands.
  const double off = 1.5 * cfg.joints[2].start_tolerance_rad;
  for (std::size_t j = 0; j < t.header.samples; ++j) t.reference_rad[t.at(j, 2)] += off;
  FaultRun r(cfg, t);
  bool ever_enabled = false;
  r.run([&](std::uint64_t) {
    for (std::size_t j = 0; j < 6; ++j)
      ever_enabled = ever_enabled || r.rig.drive(j).state() == co::DriveState::kOperationEnabled;
  });
  expect_safe_stop(r, StopCause::kStartPosition, StopCategory::kImmediate);
  EXPECT_EQ(r.ctl->reason().joint, 2);
  // |q_m − q̄_md(0)|: the offset plus where this (mismatched) robot's equilibrium puts joint 3.
  EXPECT_GT(r.ctl->reason().value, cfg.joints[2].start_tolerance_rad);
  EXPECT_LT(r.ctl->reason().value, off + 0.5);
  EXPECT_EQ(r.ctl->reason().limit, cfg.joints[2].start_tolerance_rad);
  EXPECT_FALSE(ever_enabled);
  EXPECT_LT(r.ctl->reason().cycle, 5U);  // at the first feedback
  const std::string text = rt::describe(r.ctl->reason(), r.cfg);
  EXPECT_NE(text.find("joint 3"), std::string::npos) << text;
}

TEST(ControllerFaults, NoTorqueBeforeEveryDriveIsSeenEnabled) {
  FaultRun r(default_config(), default_move(default_config()));
  std::uint64_t enabling = 0;
  bool torque_before_enabled = false;
  r.run([&](std::uint64_t) {
    if (r.ctl->phase() != Phase::kEnabling) return;
    ++enabling;
    for (std::size_t j = 0; j < 6; ++j)
      if (co::decode_statusword(r.ctl->statusword(j)) != co::DriveState::kOperationEnabled)
        torque_before_enabled = torque_before_enabled || r.ctl->command_Nm(j) != 0.0;
  });
  EXPECT_TRUE(r.ctl->completed()) << rt::describe(r.ctl->reason(), r.cfg);
  EXPECT_GT(enabling, 3U);
  EXPECT_FALSE(torque_before_enabled);
}

// Joint 1's drive cannot enable (no DC link; its EMCY is lost on the way). The other five are
// enabled, their brakes released (sim/robot_physics.hpp): each must hold the table's start
// against gravity from the cycle it is enabled until the enable timeout stops the robot, not
// sit at 0 Nm and let its link fall (stop 25's review, deployment.md's first known gap).
TEST(ControllerFaults, ADriveThatCannotEnableLeavesTheOthersHoldingUntilTheTimeout) {
  const auto cfg = default_config();
  const control::Tables tables = default_move(cfg);
  rt::ControllerOptions o;
  o.enable_timeout_cycles = 1000;
  FaultRun r(cfg, tables, o);
  r.bus.drop = [](const drivers::RxFrame& f) { return f.frame.id == 0x080 + 1; };
  r.rig.drive(0).set_main_voltage(false);
  std::array<double, 6> worst{};  // largest |q_m − q̄_md(0)| while enabled and enabling [rad]
  std::array<std::uint64_t, 6> held{};
  std::array<double, 6> ff_seen{};
  bool joint1_torque = false;
  r.run([&](std::uint64_t) {
    if (r.ctl->phase() != Phase::kEnabling) return;
    joint1_torque = joint1_torque || r.ctl->command_Nm(0) != 0.0;
    for (std::size_t j = 1; j < 6; ++j) {
      if (r.rig.drive(j).state() != co::DriveState::kOperationEnabled) continue;
      ++held[j];
      const double ref0 = tables.reference_rad[tables.at(0, j)];
      worst[j] = std::max(worst[j], std::abs(r.ctl->position_rad(j) - ref0));
      ff_seen[j] = r.ctl->command_Nm(j);
    }
  });
  expect_safe_stop(r, StopCause::kEnableTimeout, StopCategory::kImmediate);
  EXPECT_EQ(r.ctl->reason().joint, 0);
  EXPECT_FALSE(joint1_torque);
  for (std::size_t j = 1; j < 6; ++j) {
    SCOPED_TRACE("joint " + std::to_string(j + 1));
    EXPECT_GT(held[j], 900U);
    // Held: within 1 rad on the motor side (< 0.5° at the link; the PID's integral takes up
    // the payload the feedforward does not know, as while settling: 0.61 rad on joint 3) for
    // the whole second; at 0 Nm joints 2, 3 and 5 fell 42, 98 and 64 rad (stop 26, measured).
    EXPECT_LT(worst[j], 1.0);
  }
  // Joints 2 and 3 carry the arm: a torque of the feedforward's sign, at least half of it.
  for (std::size_t j : {1U, 2U}) {
    const double ff0 = tables.feedforward_Nm[tables.at(0, j)];
    ASSERT_GT(std::abs(ff0), 0.1) << j;
    EXPECT_GT(ff_seen[j] * std::copysign(1.0, ff0), 0.5 * std::abs(ff0)) << j;
  }
}

// An immediate stop mid-move, the drives braking on their own slow ramp (0x6087 at 2x rated
// torque per second) and staying in quick stop active after it (option 5): disable voltage
// must wait for each drive's standstill — sent 3 cycles after the quick stop as before, it
// switched the power stage off with the motors still turning (stop 25's review).
// hide_bit10: the drives' statusword bit 10 is cleared on its way to the controller (a drive
// that does not report the end of its quick stop): the measured standstill must do instead.
void quick_stop_ramp_case(bool hide_bit10) {
  auto cfg = default_config();
  for (auto& jc : cfg.joints) {
    jc.quick_stop.option = 5;
    jc.quick_stop.torque_slope_permille_s = 2000;
  }
  FaultRun r(cfg, default_move(cfg));
  if (hide_bit10)
    r.bus.mutate = [](drivers::RxFrame& f) {
      if (f.frame.id > 0x180 && f.frame.id <= 0x186 && !f.tx_echo) f.frame.data[1] &= 0xFB;
    };
  drivers::SimPort& other = intruder(r);
  std::array<double, 6> speed_at_stop{};   // |θ̇_m| when the quick stop began [rad/s]
  std::array<double, 6> speed_at_leave{};  // |θ̇_m| in its last cycle in quick stop active
  std::array<double, 6> speed_in_qsa{};    // (the brake zeroes it once the power stage is off)
  std::array<bool, 6> left{};
  std::array<bool, 6> halted{};  // statusword bit 10 seen in quick stop active
  r.run([&](std::uint64_t k) {
    if (k == kFaultCycle) {  // a second master's SYNC: an immediate stop
      drivers::CanFrame f;
      f.id = co::kSyncId;
      (void)other.send(1, std::span(&f, 1));
      for (std::size_t j = 0; j < 6; ++j)
        speed_at_stop[j] = std::abs(r.rig.physics()->motor(j)->velocity_rad_s());
    }
    for (std::size_t j = 0; j < 6; ++j) {
      const co::DriveState s = r.rig.drive(j).state();
      if (s == co::DriveState::kQuickStopActive) {
        if ((r.ctl->statusword(j) & co::kSwTargetReached) != 0) halted[j] = true;
        speed_in_qsa[j] = std::abs(r.rig.physics()->motor(j)->velocity_rad_s());
      }
      if (k > kFaultCycle && !left[j] && s == co::DriveState::kSwitchOnDisabled) {
        left[j] = true;
        speed_at_leave[j] = speed_in_qsa[j];
      }
    }
  });
  expect_safe_stop(r, StopCause::kForeignFrame, StopCategory::kImmediate);
  for (std::size_t j = 0; j < 6; ++j) {
    SCOPED_TRACE("joint " + std::to_string(j + 1));
    EXPECT_GT(speed_at_stop[j], 2.0);  // the move was under way: there was something to brake
    ASSERT_TRUE(left[j]);
    EXPECT_EQ(halted[j], !hide_bit10);
    EXPECT_LT(speed_at_leave[j], 0.2);
  }
  // The ramps took more than the 3 cycles the old rule waited, less than the timeout.
  EXPECT_GT(r.cycles_in(Phase::kQuickStop), 10U);
  EXPECT_LT(r.cycles_in(Phase::kQuickStop), rt::ControllerOptions{}.quick_stop_timeout_cycles / 2);
}

TEST(ControllerFaults, DisableVoltageWaitsForEachDrivesQuickStopRamp) { quick_stop_ramp_case(false); }

TEST(ControllerFaults, WithoutBit10TheMeasuredStandstillEndsTheQuickStop) {
  quick_stop_ramp_case(true);
}

// A stop in the first cycles of operation enabled (the soak's enabling phase): the motors are
// nearly at rest when the quick stop comes, so each drive's quick stop is over within a few
// cycles and the brakes hold the arm where it stood (the quick stop waits for standstill now,
// so a drive that never finished its stop would show here as the 1 s timeout). The soak's
// 2-3 rad falls, from a quick stop arriving in the very SYNC a drive was enabled, were not
// reproduced here: scripts/soak.sh is their check.
TEST(ControllerFaults, AStopRightAfterEnablingLeavesTheArmWhereItStood) {
  FaultRun r(default_config(), default_move(default_config()));
  const model::JointVector q0 = r.rig.physics()->plant().state().q_l;
  double moved = 0.0;
  bool injected = false;
  r.run([&](std::uint64_t) {
    moved = std::max(moved, (r.rig.physics()->plant().state().q_l - q0).cwiseAbs().maxCoeff());
    if (!injected && r.rig.drive(2).state() == co::DriveState::kOperationEnabled) {
      r.rig.drive(5).raise_emcy(0x4210);  // a warning: while enabling, a quick stop
      injected = true;
    }
  });
  ASSERT_TRUE(injected);
  // EMCY (the drive not yet seen enabled) or EMCY (drive still enabled): a quick stop either way.
  const StopCause cause = r.ctl->reason().cause;
  EXPECT_TRUE(cause == StopCause::kEmcy || cause == StopCause::kEmcyWarning);
  expect_safe_stop(r, cause, StopCategory::kImmediate);
  EXPECT_EQ(r.cycles_in(Phase::kSettling), 0U) << "stopped while enabling";
  EXPECT_LT(r.cycles_in(Phase::kQuickStop), 100U) << "the timeout is 1000";
  EXPECT_LT(moved, 0.01) << "[rad] at the link";
}

// A drive that reports quick stop active but whose motor speeds up (a link falling through a
// stop that does not hold it; bit 10 never set): it is not waited for, so disable voltage
// lets its brake take over within a few cycles, not after the 1000-cycle timeout. What the
// controller sees of joint 3 is rewritten: quick stop active, the motor accelerating at
// 20 000 rad/s^2 from where it was.
TEST(ControllerFaults, ADriveWhoseQuickStopDoesNotHoldIsNotWaitedFor) {
  const auto cfg = default_config();
  FaultRun r(cfg, default_move(cfg));
  drivers::SimPort& other = intruder(r);
  const std::uint32_t tpdo1 = 0x180 + cfg.joints[2].node;
  const double counts_per_rad = static_cast<double>(cfg.joints[2].encoder_counts) /
                                (2.0 * std::numbers::pi);
  bool falling = false;
  std::int32_t p0 = 0;
  double t_s = 0.0;
  r.bus.mutate = [&](drivers::RxFrame& f) {
    if (f.frame.id != tpdo1 || f.tx_echo) return;
    co::DriveTpdo1 p;
    if (co::decode_drive_tpdo1(f.frame, p) != co::PdoStatus::kOk) return;
    if (!falling) {
      if (r.ctl->phase() != Phase::kQuickStop) return;
      falling = true;
      p0 = p.position;
    }
    if (r.ctl->phase() != Phase::kQuickStop) return;  // the brake has it now
    t_s += 1e-3;
    p.statusword = 0x0217;  // quick stop active, bit 10 clear
    p.position = p0 - static_cast<std::int32_t>(0.5 * 20000.0 * t_s * t_s * counts_per_rad);
    f.frame = co::encode_drive_tpdo1(static_cast<std::uint8_t>(cfg.joints[2].node), p);
  };
  r.run([&](std::uint64_t k) {
    if (k == kFaultCycle) {
      drivers::CanFrame s;
      s.id = co::kSyncId;
      (void)other.send(1, std::span(&s, 1));
    }
  });
  ASSERT_TRUE(falling);
  expect_safe_stop(r, StopCause::kForeignFrame, StopCategory::kImmediate);
  EXPECT_LT(r.cycles_in(Phase::kQuickStop), 30U) << "the timeout is 1000 cycles";
}

TEST(ControllerFaults, ASkippedPeriodDoesNotDoubleTheVelocity) {
  // As the lost-TPDO case, but the loop itself skips a period every 7th cycle: the robot moved
  // for two periods, and the controller is told so.
  auto cfg = default_config();
  cfg.joints[0].limits.velocity_rad_s = 0.3;  // peak 0.196; twice that would trip it
  FaultRun r(cfg, default_move(cfg));
  std::uint64_t skips = 0;
  while (!r.ctl->done() && r.ctl->cycles() < 6000) {
    const std::uint32_t periods = (r.ctl->cycles() % 7 == 6) ? 2 : 1;
    skips += periods - 1;
    r.t += periods * kPeriod;
    r.rig.run_until(r.t);
    r.phases.push_back(r.ctl->cycle(r.t, periods).phase);
  }
  EXPECT_TRUE(r.ctl->completed()) << rt::describe(r.ctl->reason(), r.cfg);
  EXPECT_GT(skips, 100U);
}

TEST(ControllerFaults, TimingRulesOfTheLoop) {
  struct Case {
    const char* name;
    StopCause cause;
    std::function<void(rt::Controller&, std::uint64_t)> inject;
  };
  const std::vector<Case> cases = {
      {"clock error", StopCause::kClockError,
       [](rt::Controller& c, std::uint64_t k) {
         c.note_timing(false, 0, 0.0, k == kFaultCycle);
       }},
      {"one cycle 12 periods late", StopCause::kLateCycle,
       [](rt::Controller& c, std::uint64_t k) {
         const bool late = k == kFaultCycle;
         c.note_timing(late, late ? 1 : 0, late ? 12.0 : 0.0, false);
       }},
      {"every 10th cycle overruns", StopCause::kOverrunRate,
       [](rt::Controller& c, std::uint64_t k) {
         const bool o = k >= kFaultCycle && k % 10 == 0;  // 100 per mille > 50
         c.note_timing(o, o ? 1 : 0, 0.0, false);
       }},
  };
  for (const Case& tc : cases) {
    SCOPED_TRACE(tc.name);
    FaultRun r(default_config(), default_move(default_config()));
    r.run([&](std::uint64_t k) { tc.inject(*r.ctl, k); });
    expect_safe_stop(r, tc.cause, rt::category_of(tc.cause));
    EXPECT_LE(r.ctl->reason().cycle, kFaultCycle + 600);
    if (rt::category_of(tc.cause) == StopCategory::kControlled) {
      // The window stays above the rate during the halt: the same cause, no escalation.
      EXPECT_FALSE(r.ctl->supervisor().escalation().stopped())
          << rt::describe(r.ctl->supervisor().escalation(), r.cfg);
      EXPECT_EQ(r.cycles_in(Phase::kQuickStop), 0U);
    }
  }
}

TEST(ControllerFaults, ASecondOperatorStopEndsTheHaltWithAnImmediateStop) {
  rt::ControllerOptions o;
  o.halt_cycles = 1000;
  FaultRun r(default_config(), default_move(default_config()), o);
  r.run([&](std::uint64_t k) {
    if (k == kFaultCycle || k == kFaultCycle + 20) r.ctl->request_stop(2);
  });
  expect_safe_stop(r, StopCause::kOperator, StopCategory::kControlled);
  EXPECT_EQ(r.ctl->supervisor().escalation().cause, StopCause::kOperatorImmediate);
  EXPECT_EQ(r.ctl->supervisor().escalation().cycle, kFaultCycle + 20);
  EXPECT_LE(r.cycles_in(Phase::kHalting), 22U);
  EXPECT_GT(r.cycles_in(Phase::kQuickStop), 0U);
}

// --- faults the controller cannot act on: the drives stop themselves ----------------------------

// The controller stops cycling at `at` (killed, crashed, hung): nothing more is sent. Runs the
// robot on for up to after_ms and returns when [ms after the last cycle] no drive was in
// operation enabled any more (-1: some drive still was at the end).
double drives_stop_themselves(FaultRun& r, std::uint64_t at, int after_ms) {
  r.run([](std::uint64_t) {}, at);
  EXPECT_FALSE(r.ctl->done());
  const std::int64_t t_dead = r.t;
  for (int k = 1; k <= after_ms * 10; ++k) {
    r.rig.run_until(t_dead + k * 100'000);
    bool any = false;
    for (std::size_t j = 0; j < r.rig.drive_count(); ++j)
      any = any || r.rig.drive(j).state() == co::DriveState::kOperationEnabled;
    if (!any) return k * 0.1;
  }
  return -1;
}

TEST(ControllerFaults, ADeadMasterIsStoppedByTheDrivesInEveryPhase) {
  const auto cfg = default_config();
  const double consumer_ms = cfg.master.consumer_ms;
  // Cycles in: enabling (the drives are on the way up), settling, playing, holding.
  for (const std::uint64_t at : std::array<std::uint64_t, 5>{8, 100, 300, kFaultCycle, 1500}) {
    SCOPED_TRACE("master dies at cycle " + std::to_string(at));
    FaultRun r(cfg, default_move(cfg));
    const double stopped_ms = drives_stop_themselves(r, at, 200);
    ASSERT_GE(stopped_ms, 0.0) << "a drive stayed in operation enabled without its master";
    // The consumer time plus the fault reaction (1 ms in the emulator) and a heartbeat period.
    EXPECT_LE(stopped_ms, consumer_ms + cfg.master.heartbeat_ms + 2.0);
    std::printf("master dead at cycle %llu: no drive enabled %.1f ms later\n",
                static_cast<unsigned long long>(at), stopped_ms);
    if (at >= 100) {
      // Enabled drives went to fault (EMCY 0x8130, heartbeat) and hold no torque.
      for (std::size_t j = 0; j < 6; ++j) {
        const co::DriveState s = r.rig.drive(j).state();
        EXPECT_TRUE(s == co::DriveState::kFault || s == co::DriveState::kFaultReactionActive)
            << j << ": " << co::to_string(s);
        EXPECT_EQ(r.rig.drive(j).torque_Nm(), 0.0) << j;
      }
    }
  }
}

// ilcan-rt dies while it waits for the drives' quick-stop ramps (option 5, a slow 0x6087, as
// DisableVoltageWaitsForEachDrivesQuickStopRamp): nobody sends disable voltage any more, and
// the drives in quick stop active must still stop themselves on the master heartbeat they no
// longer get (0x1016 → 0x6007 fault), not stay powered.
TEST(ControllerFaults, ADeadMasterDuringTheQuickStopWaitIsStoppedByTheDrives) {
  auto cfg = default_config();
  for (auto& jc : cfg.joints) {
    jc.quick_stop.option = 5;
    jc.quick_stop.torque_slope_permille_s = 2000;
  }
  FaultRun r(cfg, default_move(cfg));
  r.run(
      [&](std::uint64_t k) {
        if (k == kFaultCycle) r.ctl->request_immediate_stop();
      },
      kFaultCycle + 8);
  ASSERT_EQ(r.ctl->phase(), Phase::kQuickStop) << "still waiting when the master dies";
  const std::int64_t t_dead = r.t;
  bool powered = true;
  for (int k = 1; k <= 2000 && powered; ++k) {  // 200 ms, in 100 µs steps
    r.rig.run_until(t_dead + k * 100'000);
    powered = false;
    for (std::size_t j = 0; j < 6; ++j) {
      const co::DriveState s = r.rig.drive(j).state();
      powered = powered || s == co::DriveState::kOperationEnabled ||
                s == co::DriveState::kQuickStopActive;
    }
  }
  EXPECT_FALSE(powered) << "a drive stayed in quick stop active (power stage on) without master";
  for (std::size_t j = 0; j < 6; ++j) EXPECT_EQ(r.rig.drive(j).torque_Nm(), 0.0) << j;
}

TEST(ControllerFaults, WithoutTheMasterHeartbeatADeadMasterLeavesTheDrivesEnabled) {
  // The defect this matrix guards against, kept so that the test above is known to be able to
  // fail: no master heartbeat, nothing for the drives to consume, they stay enabled (and no
  // RPDO deadline, the drives' second watch of the master).
  auto cfg = default_config();
  cfg.master.rpdo_timeout_ms = 0;
  rt::ControllerOptions o;
  o.master_heartbeat = false;
  FaultRun r(cfg, default_move(cfg), o);
  EXPECT_LT(drives_stop_themselves(r, kFaultCycle, 200), 0.0);
}

}  // namespace
