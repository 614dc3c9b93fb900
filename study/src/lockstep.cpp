// One lockstep run (lockstep.hpp).
#include "ilcan/study/lockstep.hpp"

#include <chrono>
#include <memory>

#include "ilcan/drivers/sdo_runner.hpp"
#include "ilcan/rt/device_boot.hpp"
#include "ilcan/rt/runner.hpp"
#include "ilcan/rt/trace_recorder.hpp"
#include "ilcan/sim/device_rig.hpp"
#include "ilcan/sim/sensors.hpp"

namespace ilcan::study {

LockstepResult run_lockstep(const config::RobotConfig& cfg, const control::Tables& tables,
                            const LockstepOptions& options) {
  const auto wall0 = std::chrono::steady_clock::now();
  const std::int64_t period_ns = static_cast<std::int64_t>(cfg.control_period_us) * 1000;
  const std::uint64_t max_cycles =
      options.max_cycles > 0
          ? options.max_cycles
          : rt::max_run_cycles(options.controller, tables.header.samples, cfg.control_period_us);

  sim::RigOptions ro;
  ro.physics = options.physics;
  if (!ro.physics->initial_q_l) {
    model::JointVector q0;
    for (int j = 0; j < model::kJoints; ++j)
      q0(j) = tables.reference_rad[static_cast<std::size_t>(j)] /
              cfg.joints[static_cast<std::size_t>(j)].gear_ratio;
    ro.physics->initial_q_l = q0;
  }
  if (ro.physics->tracker.capacity == 0) ro.physics->tracker.capacity = max_cycles + 16;
  sim::DeviceRig rig(cfg, ro);

  std::vector<std::string> names;
  for (const auto& b : cfg.buses) names.push_back(b.interface);
  std::unique_ptr<rt::TraceRecorder> trace;
  if (!options.trace_path.empty())
    trace = std::make_unique<rt::TraceRecorder>(options.trace_path, names, 1U << 16,
                                                rt::kLockstepEpochNs);

  // Activate: the SDO boot, traced like every other frame.
  namespace co = drivers::canopen;
  co::SdoRunner runner(
      rig.controller(), co::sim_clock(rig.network(), [&rig](std::int64_t) { rig.step_devices(); }),
      [&trace](const drivers::RxFrame& f) {
        if (trace) (void)trace->record(f);
      });
  rt::boot_devices(runner, cfg);
  if (trace) trace->drain();

  rt::Controller controller(cfg, tables, rig.controller(), {}, options.controller);
  if (trace) controller.exchange().set_frame_observer(&rt::TraceRecorder::observer, trace.get());
  const std::int64_t t0 = rig.network().now_ns();
  controller.activate(t0);
  LockstepResult r;
  sim::RobotPhysics& physics = *rig.physics();
  if (options.record_truth) r.truth.reserve(max_cycles + 4016);

  // The one loop (rt::Runner) on a virtual clock whose every advance runs the robot up to the
  // new time first: the devices answer each SYNC before the controller's next cycle.
  rt::VirtualClock clock(t0);
  clock.set_listener(
      [](void* ctx, std::int64_t, std::int64_t to) noexcept {
        static_cast<sim::DeviceRig*>(ctx)->run_until(to);
      },
      &rig);
  rt::RunnerOptions ro2;
  ro2.period_ns = period_ns;
  ro2.first_deadline_ns = t0 + period_ns;
  ro2.max_cycles = max_cycles;
  ro2.drain_every = trace ? 64 : 0;
  rt::Runner runner2(controller, clock, ro2, nullptr, trace.get());
  struct TruthCtx {
    const LockstepOptions* o;
    LockstepResult* r;
    sim::RobotPhysics* physics;
    double T;
  } truth_ctx{&options, &r, &physics, static_cast<double>(period_ns) * 1e-9};
  if (options.record_truth)
    runner2.set_hook(
        [](void* ctx, const rt::CycleInfo&, const rt::Tick&) noexcept {
          auto& c = *static_cast<TruthCtx*>(ctx);
          while (c.r->truth.size() < c.physics->steps()) {
            const sim::PlantState& ps = c.physics->plant().state();
            c.r->truth.push_back(
                {static_cast<double>(c.r->truth.size() + 1) * c.T, ps.q_l, ps.q_m});
          }
        },
        &truth_ctx);
  (void)runner2.run();
  const std::int64_t t = clock.now_ns();
  rig.run_until(t + 5 * period_ns);  // the last frames (NMT stop) reach the devices
  if (trace) {
    trace->close();
    r.trace_frames = trace->written();
    r.trace_dropped = trace->dropped();
  }
  sim::TcpTracker& tracker = rig.physics()->tracker();
  if (!options.tracker_path.empty()) sim::write_tracker_csv(options.tracker_path, tracker.samples());
  r.tracker_samples = tracker.samples().size();
  r.completed = controller.completed();
  r.stop = controller.reason();
  r.stop_text = r.completed ? "completed" : rt::describe(r.stop, cfg);
  r.cycles = controller.cycles();
  r.play_start_cycle = controller.play_start_cycle();
  r.simulated_s = static_cast<double>(t) * 1e-9;
  r.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  return r;
}

}  // namespace ilcan::study
