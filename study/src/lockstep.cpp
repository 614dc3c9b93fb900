// One lockstep run (lockstep.hpp).
#include "ilcan/study/lockstep.hpp"

#include <chrono>
#include <memory>

#include "ilcan/drivers/sdo_runner.hpp"
#include "ilcan/rt/device_boot.hpp"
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
          : tables.header.samples + options.controller.enable_timeout_cycles +
                options.controller.settle_cycles + options.controller.final_hold_cycles +
                options.controller.halt_cycles + 2 * options.controller.stop_timeout_cycles + 100;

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
  std::int64_t t = rig.network().now_ns();
  controller.activate(t);
  LockstepResult r;
  sim::RobotPhysics& physics = *rig.physics();
  if (options.record_truth) r.truth.reserve(max_cycles + 2016);
  const double T = static_cast<double>(period_ns) * 1e-9;
  auto record_truth = [&] {
    while (options.record_truth && r.truth.size() < physics.steps()) {
      const sim::PlantState& ps = physics.plant().state();
      r.truth.push_back({static_cast<double>(r.truth.size() + 1) * T, ps.q_l, ps.q_m});
    }
  };
  while (!controller.done() && controller.cycles() < max_cycles) {
    t += period_ns;
    rig.run_until(t);
    record_truth();
    (void)controller.cycle(t);
    if (trace && (controller.cycles() & 63) == 0) trace->drain();
  }
  if (!controller.done()) {
    controller.request_stop();
    for (int k = 0; k < 2000 && !controller.done(); ++k) {
      t += period_ns;
      rig.run_until(t);
      record_truth();
      (void)controller.cycle(t);
    }
  }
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
