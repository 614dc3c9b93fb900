// The one fixed-step loop (runner.hpp).
#include "ilcan/rt/runner.hpp"

namespace ilcan::rt {

namespace {
std::int64_t first_deadline(Clock& clock, const RunnerOptions& o) noexcept {
  return o.first_deadline_ns >= 0 ? o.first_deadline_ns : clock.now_ns() + o.period_ns;
}
}  // namespace

Runner::Runner(Controller& controller, Clock& clock, const RunnerOptions& options,
               CycleTelemetry* telemetry, TraceRecorder* trace) noexcept
    : controller_(controller),
      clock_(clock),
      options_(options),
      telemetry_(telemetry),
      trace_(trace),
      timer_(clock, options.period_ns, first_deadline(clock, options), options.policy) {}

bool Runner::step() noexcept {
  if (controller_.done()) return false;
  const Tick tick = timer_.wait();
  const bool clock_error = tick.status == SleepStatus::kError;
  if (clock_error) ++summary_.clock_errors;
  const CycleInfo info = controller_.cycle(tick.woke_ns, periods_);
  periods_ = 1 + tick.skipped;
  const std::int64_t end = clock_.now_ns();
  bool overrun = tick.status == SleepStatus::kLate || tick.skipped > 0 ||
                 tick.latency_ns + (end - tick.woke_ns) > options_.period_ns;
  if (telemetry_ != nullptr) {
    overrun = telemetry_->record({tick.period_ns, end - tick.woke_ns, tick.latency_ns,
                                  tick.skipped});
    consecutive_ = telemetry_->consecutive_overruns();
  } else {
    consecutive_ = overrun ? consecutive_ + 1 : 0;
  }
  const double late_periods =
      static_cast<double>(tick.latency_ns) / static_cast<double>(options_.period_ns);
  controller_.note_timing(overrun, consecutive_, late_periods, clock_error);
  if (trace_ != nullptr && options_.drain_every > 0 &&
      controller_.cycles() % options_.drain_every == 0) {
    try {
      trace_->drain();
    } catch (...) {
      // A write error is kept by the recorder and reported at close(); the loop goes on.
    }
  }
  if (hook_ != nullptr) hook_(hook_ctx_, info, tick);
  ++summary_.cycles;

  // Safety bound: the lifecycle ends by itself well before this.
  if (options_.max_cycles > 0 && controller_.cycles() >= options_.max_cycles) {
    if (over_bound_ == 0) {
      summary_.bounded = true;
      controller_.request_stop();
    } else if (over_bound_ == options_.bound_extra_cycles) {
      controller_.request_immediate_stop();
    } else if (over_bound_ >= 2 * options_.bound_extra_cycles) {
      summary_.gave_up = !controller_.done();
      return false;
    }
    ++over_bound_;
  }
  return !controller_.done();
}

RunSummary Runner::run() noexcept {
  while (step()) {
  }
  return summary_;
}

}  // namespace ilcan::rt
