// No allocation in the whole cyclic loop: rt::Runner (timer → Controller::cycle → telemetry →
// overrun policy → trace drain → hook) on a virtual clock whose listener runs the virtual robot
// (elastic plant, drive emulators, IMU) up to each deadline, with the trace recorder attached and
// faults injected on the way — error frames, lost TPDOs, EMCYs (error reset), a foreign-looking
// burst of unknown frames — over ≥ 100 000 cycles, ending in a controlled halt (an EMCY warning),
// disable operation, disable voltage and NMT stop. Every operator new, malloc, calloc and realloc
// of the process is counted from the first cycle to the last (rt_alloc_test.cpp).
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <string>

#include "ilcan/config/robot_config.hpp"
#include "ilcan/control/tables.hpp"
#include "ilcan/drivers/error_frame.hpp"
#include "ilcan/drivers/sdo_runner.hpp"
#include "ilcan/model/dynamics.hpp"
#include "ilcan/model/robot_model.hpp"
#include "ilcan/rt/device_boot.hpp"
#include "ilcan/rt/runner.hpp"
#include "ilcan/rt/telemetry.hpp"
#include "ilcan/rt/trace_recorder.hpp"
#include "ilcan/sim/device_rig.hpp"
#include "ilcan/sim/robot_physics.hpp"

#include "alloc_counter.hpp"
#include "forwarding_bus.hpp"

using namespace ilcan;
namespace co = drivers::canopen;

namespace ilcan::test {
//! controller_alloc_test.cpp: a slow periodic gravity-compensated move around home.
control::Tables periodic_move(const config::RobotConfig& cfg, std::size_t samples);
}  // namespace ilcan::test

namespace {

// In front of the controller's port, allocation-free: every 997th receive call an error-warning
// error frame, every 500th TPDO1 of joint 2 lost, every 1000th call an EMCY 0x0000 (error reset)
// of node 3, and from `warn_at` on an EMCY warning of node 6 (the stop at the end).
class InjectBus final : public test::ForwardingBus {
 public:
  using ForwardingBus::ForwardingBus;
  std::size_t receive(std::span<drivers::RxFrame> out) noexcept override {
    ++calls_;
    std::size_t n = 0;
    const auto add = [&](const drivers::CanFrame& f, std::uint8_t iface) {
      if (n < out.size()) {
        out[n].frame = f;
        out[n].iface = iface;
        out[n].tx_echo = false;
        out[n].t_ns = 0;
        ++n;
        ++injected;
      }
    };
    if (calls_ % 997 == 0)
      add(drivers::make_error_frame(drivers::kErrCrtl, drivers::kCtrlRxWarning, 0, 96), 0);
    if (calls_ % 1000 == 0) {
      drivers::CanFrame e;
      e.id = 0x083;
      e.len = 8;  // EMCY 0x0000: error reset, no error
      add(e, 0);
    }
    if (calls_ == warn_at) {
      drivers::CanFrame e;
      e.id = 0x086;
      e.len = 8;
      e.data[0] = 0x10;  // 0x4210: excess temperature (a warning: the drive stays enabled)
      e.data[1] = 0x42;
      e.data[2] = 0x08;
      add(e, 1);
    }
    const std::size_t got = inner_.receive(out.subspan(n));
    std::size_t w = n;
    for (std::size_t i = n; i < n + got; ++i) {
      if (out[i].frame.id == 0x182 && !out[i].tx_echo && (++tpdos_ % 500) == 0) {
        ++lost;
        continue;
      }
      out[w++] = out[i];
    }
    return w;
  }
  std::uint64_t warn_at = 0;
  std::uint64_t injected = 0;
  std::uint64_t lost = 0;

 private:
  std::uint64_t calls_ = 0;
  std::uint64_t tpdos_ = 0;
};

struct HookCounts {
  std::uint64_t cycles = 0;
  std::uint64_t played = 0;
  std::array<std::uint64_t, 9> phases{};
};

TEST(RtAlloc, RunnerWholeLoopAllocatesNothingOver100kCyclesWithTraceAndFaults) {
  const auto cfg =
      config::load_robot_config(std::string(ILCAN_SOURCE_DIR) + "/config/default.yaml");
  constexpr std::size_t kSamples = 100'000;
  const control::Tables tables = test::periodic_move(cfg, kSamples);
  sim::RigOptions ro;
  ro.physics = sim::PhysicsOptions{};
  ro.physics->initial_q_l = sim::home_posture();
  ro.physics->tracker.capacity = kSamples + 20'000;
  sim::DeviceRig rig(cfg, ro);
  co::SdoRunner boot(rig.controller(),
                     co::sim_clock(rig.network(), [&](std::int64_t) { rig.step_devices(); }));
  rt::boot_devices(boot, cfg);

  InjectBus bus(rig.controller());
  rt::ControllerOptions o;
  o.final_hold_cycles = 500;
  rt::Controller ctl(cfg, tables, bus, {}, o);
  const std::string trace_path = std::string(ILCAN_BINARY_DIR) + "/runner_alloc_trace.log";
  std::vector<std::string> names;
  for (const auto& b : cfg.buses) names.push_back(b.interface);
  rt::TraceRecorder trace(trace_path, names, 1U << 16, rt::kLockstepEpochNs);
  ctl.exchange().set_frame_observer(&rt::TraceRecorder::observer, &trace);

  const std::int64_t t0 = rig.network().now_ns();
  ctl.activate(t0);
  rt::VirtualClock clock(t0);
  clock.set_listener(
      [](void* ctx, std::int64_t, std::int64_t to) noexcept {
        static_cast<sim::DeviceRig*>(ctx)->run_until(to);
      },
      &rig);
  rt::CycleTelemetry telemetry(1'000'000);
  rt::RunnerOptions opt;
  opt.period_ns = 1'000'000;
  opt.first_deadline_ns = t0 + opt.period_ns;
  opt.max_cycles = kSamples + 30'000;
  opt.drain_every = 64;
  rt::Runner runner(ctl, clock, opt, &telemetry, &trace);
  HookCounts counts;
  runner.set_hook(
      [](void* c, const rt::CycleInfo& info, const rt::Tick&) noexcept {
        auto& h = *static_cast<HookCounts*>(c);
        ++h.cycles;
        h.played += info.playing ? 1 : 0;
        ++h.phases[static_cast<std::size_t>(info.phase)];
      },
      &counts);
  // The warning comes late in the table: ~100 000 cycles of play, then the halt path.
  bus.warn_at = kSamples;  // receive calls: one per cycle (fewer than 64 frames a cycle)

  const std::uint64_t a0 = test::allocations_so_far();
  test::count_allocations(true);
  const rt::RunSummary sum = runner.run();
  test::count_allocations(false);
  const std::uint64_t allocs = test::allocations_so_far() - a0;
  trace.close();

  EXPECT_EQ(allocs, 0U) << (test::counts_malloc() ? "operator new + malloc/calloc/realloc"
                                                  : "operator new (sanitizer build)");
  ASSERT_TRUE(ctl.done());
  EXPECT_FALSE(sum.gave_up);
  EXPECT_GE(sum.cycles, 100'000U);
  EXPECT_GE(counts.played, 95'000U);
  EXPECT_EQ(ctl.reason().cause, rt::StopCause::kEmcyWarning) << rt::describe(ctl.reason(), cfg);
  EXPECT_GT(counts.phases[static_cast<std::size_t>(rt::Phase::kHalting)], 50U);
  EXPECT_GT(counts.phases[static_cast<std::size_t>(rt::Phase::kDisableOperation)], 0U);
  EXPECT_GT(bus.injected, 200U);
  EXPECT_GT(bus.lost, 100U);
  EXPECT_EQ(trace.dropped(), 0U);
  EXPECT_GT(trace.written(), 1'000'000U);
  EXPECT_GT(ctl.exchange().heartbeats_sent(), 3 * 20'000U);  // every 5 ms on three buses
}

}  // namespace
