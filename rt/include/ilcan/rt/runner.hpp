// The one fixed-step loop (ARCHITECTURE.md), used by ilcan-rt and by the lockstep alike:
//
//   timer.wait() → controller.cycle(woke, periods) → telemetry → overrun policy
//   (Controller::note_timing: consecutive overruns, the windowed rate, one cycle's lateness,
//   a failing clock) → trace observer (the BusExchange frame observer feeds the recorder; a
//   recorder without its writer thread is drained here every drain_every cycles) → hook.
//
// The clock is injected: MonotonicClock with absolute sleeps for deployment, VirtualClock for
// the lockstep (its listener runs the simulated robot up to each deadline, so the robot and
// the controller advance in lockstep, bit-for-bit repeatable). The bus is the controller's.
// periods passed to cycle(): 1 + the grid points the timer skipped before this cycle, so the
// velocity and the PID integrate over the real elapsed time.
//
// Safety bound: after max_cycles the runner requests a controlled stop; if the lifecycle has
// not ended bound_extra_cycles later, an immediate stop; the loop ends at the latest another
// bound_extra_cycles after that (a controller that never reaches kDone is a defect, and the
// drives then stop themselves on the master heartbeat they no longer get).
//
// step() and run() are noexcept and allocation-free (tests/rt_alloc counts malloc and
// operator new over ≥ 100 000 cycles of run()).
#pragma once

#include <cstdint>

#include "ilcan/rt/clock.hpp"
#include "ilcan/rt/controller.hpp"
#include "ilcan/rt/telemetry.hpp"
#include "ilcan/rt/trace_recorder.hpp"

namespace ilcan::rt {

struct RunnerOptions {
  std::int64_t period_ns = 1'000'000;     //!< wall period of one cycle [ns] (× --time-scale)
  std::int64_t first_deadline_ns = -1;    //!< cycle 0's deadline [ns]; < 0: now + period
  std::uint64_t max_cycles = 0;           //!< safety bound [cycles] (0: none)
  std::uint64_t bound_extra_cycles = 2000;  //!< after the bound: stop, then give up [cycles]
  std::uint32_t drain_every = 0;          //!< drain the trace every N cycles (0: its thread does)
  OverrunPolicy policy = OverrunPolicy::kSkip;
};

//! What one run did.
struct RunSummary {
  std::uint64_t cycles = 0;        //!< cycles run
  std::uint64_t clock_errors = 0;  //!< failed sleeps
  bool bounded = false;            //!< the safety bound was reached (the lifecycle did not end)
  bool gave_up = false;            //!< the loop ended without the controller reaching kDone
};

class Runner {
 public:
  //! Called after every cycle with what it did (status publishing, ground truth in the
  //! lockstep). Must be noexcept, lock-free and allocation-free.
  using Hook = void (*)(void* context, const CycleInfo& info, const Tick& tick) noexcept;

  //! telemetry and trace may be nullptr. All objects must outlive the runner.
  Runner(Controller& controller, Clock& clock, const RunnerOptions& options,
         CycleTelemetry* telemetry = nullptr, TraceRecorder* trace = nullptr) noexcept;

  void set_hook(Hook fn, void* context) noexcept {
    hook_ = fn;
    hook_ctx_ = context;
  }

  //! One cycle. False when the loop is over (the controller is done, or the bound gave up).
  bool step() noexcept;
  //! Cycles until the controller is done (or the bound gives up).
  RunSummary run() noexcept;

  [[nodiscard]] const RunSummary& summary() const noexcept { return summary_; }
  [[nodiscard]] const PeriodicTimer& timer() const noexcept { return timer_; }

 private:
  Controller& controller_;
  Clock& clock_;
  RunnerOptions options_;
  CycleTelemetry* telemetry_;
  TraceRecorder* trace_;
  PeriodicTimer timer_;
  Hook hook_ = nullptr;
  void* hook_ctx_ = nullptr;
  RunSummary summary_{};
  std::uint32_t periods_ = 1;       //!< periods the next cycle covers
  std::uint64_t consecutive_ = 0;   //!< overruns in a row (without telemetry)
  std::uint64_t over_bound_ = 0;    //!< cycles past the bound
};

}  // namespace ilcan::rt
