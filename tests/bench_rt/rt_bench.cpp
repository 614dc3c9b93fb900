// Cost of the real-time controller.
// BM_ControllerCycle: one Controller::cycle() — drain and decode every frame of a realistic
// cycle (6 TPDO1, 2 IMU TPDOs, the echoes of the 6 RPDOs and 3 SYNCs, a heartbeat now and
// then), supervise, six PIDs + table sample, encode 6 RPDOs + 3 SYNCs — on a replay bus that
// hands it frames recorded from a lockstep run (the robot holding its final pose; the frames'
// receive times are moved to "now" so heartbeat supervision stays live). Each cycle is timed on
// its own (steady_clock); p50/p99/max [ns] are counters, and a histogram is printed.
// BM_Lockstep: controller + virtual robot (DeviceRig with physics: plant, 6 drive emulators,
// IMU, simulated buses) in lockstep; 1000 cycles (1 s simulated) per iteration. Counters: the
// real-time factor (rtf = simulated / wall time) and the share of wall time in the simulator.
// Argument: DeviceRig::run_until's device step [µs].
// Measured (2-core loaded VM, RelWithDebInfo, 2026-12): cycle p50 ≈ 0.6 µs, p99 ≈ 0.9 µs,
// p99.9 ≈ 15 µs, max 1–16 ms (preemption by the host). Lockstep (Release; this VM runs in a fast
// and a slow phase ≈ 1.35× apart as the host loads it, so builds are compared in alternating
// runs): 100 µs device step, 2026-12-15, 24 pairs: 14.6–15.6 ms per simulated
// second in the fast phase (rtf 64–68), 19.4–20.7 ms in the slow one (rtf 48–52), against
// 17.5–18.3 / 22.2–26.3 ms for the build before (paired median 0.85–0.88×); 1 ms step 14.2–19.9
// ms. perf now: ~70 % the plant (CRBA 19 %, RNEA 18 %, ElasticPlant::derivative 16 % with the
// L D Lᵀ solve, the factorization 7 %, libm exp and sincos 6 %; BM_PlantStep1ms 8.6–9.3 µs in
// the fast phase), ~12 % the network (advance_to 4 %, exact frame length 4.6 %, port receive/send
// 2.6 %), ~10 % the devices, ~4 % the controller.
// What went (2026-12-15, later): general 3×3 rotation products for joints that are elementary
// rotations about ±e_i (all six of the shipped URDF: 4 products, not 9, bit-identical); a 6×6
// LLᵀ with √ and 1/√ per column solved after both passes (now L D Lᵀ between CRBA and RNEA, so
// its divisions overlap RNEA, and the motor side before the solve); CRBA's q-independent shift
// terms; the sensors' own sincos (they read the plant's). Tried and dropped: the rotations with
// run-time indices (1.5× slower: the vectors leave the registers), the axis dot product as a
// switch (1.35× slower RBD), M⁻¹ formed during RNEA to leave only a product (slower), one sincos
// per 1 ms step instead of per substep (≈ 2 %, but step(1 ms) would no longer equal five
// step(0.2 ms)), LTO (no change), -march=x86-64-v3 (the benchmark segfaulted; probably Eigen's
// alignment against liborocos-kdl built for the baseline ISA, not investigated). Earlier
// (2026-12-15, before): DriveEmulator's update_outputs on every device step (now only when an input
// changed), SimNetwork's scan of every bus per event and frames built on the stack, a dictionary
// read of 0x1017 per device step, the plant's angle series one division at a time; before that:
// KDL's FK/Jacobian/J̇q̇ for the IMU and the tracker (~14 %), Eigen's LLT (~9 %), 3 of 4 sincos per
// RK4 substep, one of 21 rigid-body evaluations per step. An event-driven DeviceRig::run_until
// (devices stepped only on frames or due timers) gained nothing measurable.
//   ilcan_rt_bench [--benchmark_filter=...]
#include <benchmark/benchmark.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>
#include <numbers>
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

namespace {

using namespace ilcan;  // NOLINT(google-build-using-namespace)
namespace co = drivers::canopen;
constexpr std::int64_t kPeriod = 1'000'000;  // [ns]

config::RobotConfig default_config() {
  return config::load_robot_config(std::string(ILCAN_SOURCE_DIR) + "/config/default.yaml");
}

// A gravity-compensated joint move of 0.1 rad on every joint over 0.5 s, then rest.
control::Tables joint_move(const config::RobotConfig& cfg, std::size_t samples) {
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
    const double ts = std::min(static_cast<double>(j) * h.sample_period_s, 0.5);
    const double s = 0.5 * (1.0 - std::cos(std::numbers::pi * ts / 0.5));
    const model::JointVector q = sim::home_posture() + model::JointVector::Constant(0.1 * s);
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

// Live: forwards to the rig's port and records what each cycle received. Replay: hands out the
// recorded cycles round-robin (receive times set to now), swallows what is sent.
class SwitchBus final : public test::ForwardingBus {
 public:
  using ForwardingBus::ForwardingBus;
  drivers::SendResult send(std::size_t iface,
                           std::span<const drivers::CanFrame> frames) noexcept override {
    if (replay_) {
      sent_ += frames.size();
      return {frames.size(), drivers::BusStatus::kOk};
    }
    return inner_.send(iface, frames);
  }
  std::size_t receive(std::span<drivers::RxFrame> out) noexcept override {
    if (!replay_) {
      const std::size_t n = inner_.receive(out);
      if (recording_)
        for (std::size_t i = 0; i < n; ++i) frames_.push_back(out[i]);
      return n;
    }
    std::size_t n = 0;
    const std::size_t end = bounds_[cycle_ + 1];
    while (n < out.size() && next_ < end) {
      out[n] = frames_[next_++];
      out[n++].t_ns = now_;
    }
    return n;
  }

  void record_cycle() {
    if (bounds_.empty()) bounds_.push_back(frames_.size());
    recording_ = true;
  }
  void end_cycle() {
    if (recording_) bounds_.push_back(frames_.size());
  }
  void start_replay() {
    recording_ = false;
    replay_ = true;
    cycle_ = bounds_.size() - 2;  // the first next_cycle() wraps to 0
  }
  void next_cycle(std::int64_t now_ns) noexcept {
    cycle_ = cycle_ + 2 < bounds_.size() ? cycle_ + 1 : 0;
    next_ = bounds_[cycle_];
    now_ = now_ns;
  }
  [[nodiscard]] std::size_t recorded_cycles() const { return bounds_.size() - 1; }
  [[nodiscard]] std::size_t recorded_frames() const { return frames_.size(); }
  [[nodiscard]] std::uint64_t sent() const { return sent_; }

 private:
  bool replay_ = false, recording_ = false;
  std::vector<drivers::RxFrame> frames_;
  std::vector<std::size_t> bounds_;  // cycle k: frames_[bounds_[k], bounds_[k+1])
  std::size_t cycle_ = 0, next_ = 0;
  std::int64_t now_ = 0;
  std::uint64_t sent_ = 0;
};

sim::RigOptions physics_rig(sim::Realism realism = sim::Realism::kPaper) {
  sim::RigOptions ro;
  ro.physics = sim::PhysicsOptions{};
  ro.physics->realism = realism;
  ro.physics->initial_q_l = sim::home_posture();
  return ro;
}

// Controller + virtual robot, booted; the table plays once, then the final pose is held for
// (practically) ever.
struct Lockstep {
  config::RobotConfig cfg = default_config();
  control::Tables tables = joint_move(cfg, 600);
  sim::DeviceRig rig;
  SwitchBus bus{rig.controller()};
  std::unique_ptr<rt::Controller> ctl;
  std::int64_t t = 0;

  explicit Lockstep(sim::Realism realism = sim::Realism::kPaper) : rig(cfg, physics_rig(realism)) {
    co::SdoRunner runner(rig.controller(), co::sim_clock(rig.network(), [this](std::int64_t) {
                           rig.step_devices();
                         }));
    rt::boot_devices(runner, cfg);
    rt::ControllerOptions o;
    o.final_hold_cycles = std::numeric_limits<std::uint32_t>::max();
    ctl = std::make_unique<rt::Controller>(cfg, tables, bus, std::vector<std::size_t>{}, o);
    t = rig.network().now_ns();
    ctl->activate(t);
  }
  void cycle(std::int64_t step_ns = 100'000) {
    t += kPeriod;
    rig.run_until(t, step_ns);
    (void)ctl->cycle(t);
  }
};

void BM_ControllerCycle(benchmark::State& state) {
  Lockstep ls;
  while (ls.ctl->phase() != rt::Phase::kHolding && ls.ctl->cycles() < 5000) ls.cycle();
  for (int k = 0; k < 500; ++k) ls.cycle();  // settle on the final pose
  for (int k = 0; k < 1000; ++k) {           // record 1 s of frames (heartbeats included)
    ls.bus.record_cycle();
    ls.cycle();
    ls.bus.end_cycle();
  }
  if (ls.ctl->phase() != rt::Phase::kHolding) {
    state.SkipWithError("the lockstep run did not reach the final hold");
    return;
  }
  ls.bus.start_replay();
  std::vector<std::int64_t> ns;
  ns.reserve(1U << 22);
  std::int64_t t = ls.t;
  for (auto _ : state) {
    t += kPeriod;
    ls.bus.next_cycle(t);
    const auto a = std::chrono::steady_clock::now();
    const rt::CycleInfo info = ls.ctl->cycle(t);
    const auto b = std::chrono::steady_clock::now();
    benchmark::DoNotOptimize(info);
    const auto d = std::chrono::duration_cast<std::chrono::nanoseconds>(b - a).count();
    if (ns.size() < ns.capacity()) ns.push_back(d);
    state.SetIterationTime(static_cast<double>(d) * 1e-9);
  }
  if (ls.ctl->reason().stopped()) {
    state.SkipWithError(
        ("the controller stopped during the replay: " + rt::describe(ls.ctl->reason(), ls.cfg))
            .c_str());
    return;
  }
  std::sort(ns.begin(), ns.end());
  auto pct = [&](double p) {
    return static_cast<double>(
        ns[std::min(ns.size() - 1, static_cast<std::size_t>(p * static_cast<double>(ns.size())))]);
  };
  state.counters["p50_ns"] = pct(0.50);
  state.counters["p99_ns"] = pct(0.99);
  state.counters["p999_ns"] = pct(0.999);
  state.counters["max_ns"] = static_cast<double>(ns.back());
  state.counters["frames_per_cycle"] =
      static_cast<double>(ls.bus.recorded_frames()) / static_cast<double>(ls.bus.recorded_cycles());
  // Histogram (log2 buckets), to stderr so the benchmark's table stays machine-readable.
  std::array<std::size_t, 24> h{};
  for (const std::int64_t d : ns)
    ++h[std::min<std::size_t>(h.size() - 1, static_cast<std::size_t>(std::log2(static_cast<double>(
                                                std::max<std::int64_t>(d, 1)))))];
  std::fprintf(stderr, "BM_ControllerCycle: %zu cycles, %.1f frames received per cycle\n",
               ns.size(), state.counters["frames_per_cycle"].value);
  for (std::size_t i = 0; i < h.size(); ++i)
    if (h[i] != 0)
      std::fprintf(stderr, "  [%7.0f, %7.0f) ns  %9zu  %6.3f %%\n",
                   std::ldexp(1.0, static_cast<int>(i)), std::ldexp(1.0, static_cast<int>(i) + 1),
                   h[i], 100.0 * static_cast<double>(h[i]) / static_cast<double>(ns.size()));
}
BENCHMARK(BM_ControllerCycle)->UseManualTime()->Iterations(200'000)->Unit(benchmark::kNanosecond);

void BM_Lockstep(benchmark::State& state) {
  const std::int64_t step_ns = state.range(0) * 1000;
  // Second argument: the realism preset (0 ideal, 1 paper: the virtual robot before issue 17,
  // 2 real: transmission, ADIS16400 chain, true kinematics).
  const auto realism = static_cast<sim::Realism>(state.range(1));
  state.SetLabel(sim::to_string(realism));
  Lockstep ls(realism);
  double sim_s = 0, ctl_s = 0;
  std::uint64_t cycles = 0;
  for (auto _ : state) {
    for (int k = 0; k < 1000; ++k) {
      ls.t += kPeriod;
      const auto a = std::chrono::steady_clock::now();
      ls.rig.run_until(ls.t, step_ns);
      const auto b = std::chrono::steady_clock::now();
      (void)ls.ctl->cycle(ls.t);
      const auto c = std::chrono::steady_clock::now();
      sim_s += std::chrono::duration<double>(b - a).count();
      ctl_s += std::chrono::duration<double>(c - b).count();
      ++cycles;
    }
  }
  if (ls.ctl->reason().stopped()) {
    state.SkipWithError(
        ("the controller stopped: " + rt::describe(ls.ctl->reason(), ls.cfg)).c_str());
    return;
  }
  const double simulated = static_cast<double>(cycles) * 1e-3;
  state.counters["rtf"] = simulated / (sim_s + ctl_s);
  state.counters["sim_share"] = sim_s / (sim_s + ctl_s);
  state.counters["sim_us_per_cycle"] = 1e6 * sim_s / static_cast<double>(cycles);
  state.counters["ctl_us_per_cycle"] = 1e6 * ctl_s / static_cast<double>(cycles);
}
BENCHMARK(BM_Lockstep)
    ->Args({100, 1})
    ->Args({100, 2})
    ->Args({1000, 1})
    ->Args({1000, 2})
    ->Unit(benchmark::kMillisecond)
    ->MinTime(3.0);

}  // namespace

BENCHMARK_MAIN();
