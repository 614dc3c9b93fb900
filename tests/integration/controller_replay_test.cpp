// Determinism of the controller (controller.hpp: "the output frames depend only on the received
// frames and their order"): a lockstep run against the virtual robot is recorded at the
// controller's CanBus — per cycle, what receive() returned and what send() got — then the same
// frames are fed, cycle by cycle, to a fresh Controller on a replay bus, which must transmit the
// same frames bit for bit (interface, id, flags, length, data, order).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include "ilcan/config/robot_config.hpp"
#include "ilcan/control/tables.hpp"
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

namespace {

constexpr std::int64_t kPeriod = 1'000'000;  // [ns]

config::RobotConfig default_config() {
  return config::load_robot_config(std::string(ILCAN_SOURCE_DIR) + "/config/default.yaml");
}

// The gravity-compensated joint move of lockstep_run_test.cpp.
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

struct Sent {
  std::size_t iface = 0;
  drivers::CanFrame frame;
};

// What one cycle saw at the controller's CanBus.
struct CycleRecord {
  std::int64_t now_ns = 0;
  std::vector<drivers::RxFrame> rx;  // what receive() returned, in order
  std::vector<Sent> tx;              // what send() got, in order
};

bool same_frame(const drivers::CanFrame& a, const drivers::CanFrame& b) {
  return a.id == b.id && a.len == b.len && a.flags == b.flags && a.fd_flags == b.fd_flags &&
         a.len8_dlc == b.len8_dlc && std::memcmp(a.data.data(), b.data.data(), a.data.size()) == 0;
}

// Records per cycle in front of the live port.
class RecordingBus final : public test::ForwardingBus {
 public:
  using ForwardingBus::ForwardingBus;
  drivers::SendResult send(std::size_t iface,
                           std::span<const drivers::CanFrame> frames) noexcept override {
    const drivers::SendResult r = inner_.send(iface, frames);
    for (const auto& f : frames) cycles.back().tx.push_back({iface, f});
    return r;
  }
  std::size_t receive(std::span<drivers::RxFrame> out) noexcept override {
    std::size_t n = 0;
    while (n < out.size() && inner_.receive(out.subspan(n, 1)) == 1) {
      // Loss on the way (after the boot): a dropped frame is one receive() never returned.
      if (loss_probability > 0 &&
          std::uniform_real_distribution<double>(0, 1)(rng_) < loss_probability)
        continue;
      cycles.back().rx.push_back(out[n++]);
    }
    return n;
  }
  void begin_cycle(std::int64_t now_ns) {
    cycles.emplace_back();
    cycles.back().now_ns = now_ns;
  }
  std::vector<CycleRecord> cycles;
  double loss_probability = 0;

 private:
  std::mt19937_64 rng_{7};
};

// Hands out a recorded cycle's frames; records what is sent.
class ReplayBus final : public drivers::CanBus {
 public:
  explicit ReplayBus(std::size_t interfaces) : n_(interfaces) {}
  std::size_t interface_count() const noexcept override { return n_; }
  std::string_view interface_name(std::size_t) const noexcept override { return "replay"; }
  bool fd_capable(std::size_t) const noexcept override { return false; }
  drivers::SendResult send(std::size_t iface,
                           std::span<const drivers::CanFrame> frames) noexcept override {
    for (const auto& f : frames) tx.push_back({iface, f});
    return {frames.size(), drivers::BusStatus::kOk};
  }
  std::size_t receive(std::span<drivers::RxFrame> out) noexcept override {
    std::size_t n = 0;
    while (n < out.size() && next_ < rx_->size()) out[n++] = (*rx_)[next_++];
    return n;
  }
  const drivers::BusCounters& counters(std::size_t) const noexcept override { return c_; }
  void begin_cycle(const std::vector<drivers::RxFrame>& rx) {
    rx_ = &rx;
    next_ = 0;
    tx.clear();
  }
  [[nodiscard]] bool all_taken() const { return next_ == rx_->size(); }
  std::vector<Sent> tx;

 private:
  std::size_t n_;
  const std::vector<drivers::RxFrame>* rx_ = nullptr;
  std::size_t next_ = 0;
  drivers::BusCounters c_{};
};

struct Recorded {
  std::int64_t activate_ns = 0;
  std::vector<CycleRecord> cycles;
  rt::StopReason reason;
  bool completed = false;
};

// A lockstep run on a RecordingBus; stop_at: cycle of an operator stop (0: none).
Recorded record_run(const config::RobotConfig& cfg, const control::Tables& tables,
                    const sim::RigOptions& ro, std::uint64_t stop_at, double loss = 0) {
  sim::DeviceRig rig(cfg, ro);
  co::SdoRunner runner(rig.controller(),
                       co::sim_clock(rig.network(), [&rig](std::int64_t) { rig.step_devices(); }));
  rt::boot_devices(runner, cfg);
  RecordingBus bus(rig.controller());
  bus.loss_probability = loss;
  rt::Controller ctl(cfg, tables, bus);
  Recorded r;
  std::int64_t t = rig.network().now_ns();
  r.activate_ns = t;
  ctl.activate(t);
  while (!ctl.done() && ctl.cycles() < 10'000) {
    if (stop_at != 0 && ctl.cycles() == stop_at) ctl.request_stop(2);
    t += kPeriod;
    rig.run_until(t);
    bus.begin_cycle(t);
    (void)ctl.cycle(t);
  }
  r.cycles = std::move(bus.cycles);
  r.reason = ctl.reason();
  r.completed = ctl.completed();
  return r;
}

// Replays into a fresh controller; returns the number of cycles compared. Fails on the first
// difference, naming cycle and frame.
std::size_t replay_and_compare(const config::RobotConfig& cfg, const control::Tables& tables,
                               const Recorded& rec, std::uint64_t stop_at) {
  ReplayBus bus(cfg.buses.size());
  rt::Controller ctl(cfg, tables, bus);
  ctl.activate(rec.activate_ns);
  std::size_t k = 0;
  for (; k < rec.cycles.size(); ++k) {
    const CycleRecord& c = rec.cycles[k];
    if (stop_at != 0 && k == stop_at) ctl.request_stop(2);
    bus.begin_cycle(c.rx);
    (void)ctl.cycle(c.now_ns);
    EXPECT_TRUE(bus.all_taken()) << "cycle " << k;
    if (bus.tx.size() != c.tx.size()) {
      ADD_FAILURE() << "cycle " << k << ": replay sent " << bus.tx.size() << " frames, the run "
                    << c.tx.size();
      return k;
    }
    for (std::size_t i = 0; i < c.tx.size(); ++i) {
      if (bus.tx[i].iface != c.tx[i].iface || !same_frame(bus.tx[i].frame, c.tx[i].frame)) {
        ADD_FAILURE() << "cycle " << k << " frame " << i << ": id 0x" << std::hex
                      << bus.tx[i].frame.id << " vs 0x" << c.tx[i].frame.id;
        return k;
      }
    }
  }
  EXPECT_TRUE(ctl.done());
  EXPECT_EQ(ctl.reason().cause, rec.reason.cause);
  EXPECT_EQ(ctl.reason().cycle, rec.reason.cycle);
  EXPECT_EQ(ctl.completed(), rec.completed);
  return k;
}

sim::RigOptions physics_rig(std::uint64_t seed) {
  sim::RigOptions ro;
  ro.seed = seed;
  ro.physics = sim::PhysicsOptions{};
  ro.physics->seed = seed;
  ro.physics->initial_q_l = sim::home_posture();
  return ro;
}

std::size_t frames_sent(const Recorded& r) {
  std::size_t n = 0;
  for (const auto& c : r.cycles) n += c.tx.size();
  return n;
}

TEST(ControllerReplay, AWholeRunReplaysBitForBit) {
  const auto cfg = default_config();
  const control::Tables tables = joint_move(cfg, 0.1, 0.6, 900);
  const Recorded rec = record_run(cfg, tables, physics_rig(21), 0);
  ASSERT_TRUE(rec.completed) << rt::describe(rec.reason, cfg);
  ASSERT_GT(rec.cycles.size(), 1400U);
  // The run is no trivial one: every cycle 6 RPDOs + 3 SYNCs until the end.
  EXPECT_GT(frames_sent(rec), rec.cycles.size() * 8);
  EXPECT_EQ(replay_and_compare(cfg, tables, rec, 0), rec.cycles.size());
}

TEST(ControllerReplay, ARunWithBusLossAndAnOperatorStopReplaysBitForBit) {
  const auto cfg = default_config();
  const control::Tables tables = joint_move(cfg, 0.1, 0.6, 900);
  // 0.5 % of the received frames lost: irregular cycles (missing TPDOs, IMU gaps).
  const Recorded rec = record_run(cfg, tables, physics_rig(33), 700, 5e-3);
  ASSERT_EQ(rec.reason.cause, rt::StopCause::kOperator) << rt::describe(rec.reason, cfg);
  std::size_t short_cycles = 0;  // cycles in which some device's frame was lost
  for (std::size_t k = 1; k + 1 < rec.cycles.size(); ++k)
    if (rec.cycles[k].rx.size() < rec.cycles[k - 1].rx.size()) ++short_cycles;
  EXPECT_GT(short_cycles, 10U);
  EXPECT_EQ(replay_and_compare(cfg, tables, rec, 700), rec.cycles.size());
}

TEST(ControllerReplay, AChangedFrameChangesTheOutput) {
  // The comparison is not vacuous: one TPDO position changed in one cycle changes later frames.
  const auto cfg = default_config();
  const control::Tables tables = joint_move(cfg, 0.1, 0.6, 900);
  Recorded rec = record_run(cfg, tables, physics_rig(21), 0);
  ASSERT_GT(rec.cycles.size(), 600U);
  bool changed = false;
  for (auto& f : rec.cycles[500].rx)
    if (f.frame.id == 0x182 && !f.tx_echo) {
      f.frame.data[3] ^= 0x10;  // position actual of joint 2, bit 12 of the counts
      changed = true;
    }
  ASSERT_TRUE(changed);
  ReplayBus bus(cfg.buses.size());
  rt::Controller ctl(cfg, tables, bus);
  ctl.activate(rec.activate_ns);
  std::size_t differing = 0;
  for (std::size_t k = 0; k < 510; ++k) {
    bus.begin_cycle(rec.cycles[k].rx);
    (void)ctl.cycle(rec.cycles[k].now_ns);
    bool same = bus.tx.size() == rec.cycles[k].tx.size();
    for (std::size_t i = 0; same && i < bus.tx.size(); ++i)
      same = same_frame(bus.tx[i].frame, rec.cycles[k].tx[i].frame);
    if (k < 500) {
      ASSERT_TRUE(same) << k;
    } else {
      differing += same ? 0 : 1;
    }
  }
  EXPECT_GT(differing, 0U);
}

}  // namespace
