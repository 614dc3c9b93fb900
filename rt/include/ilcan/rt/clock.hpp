// The clocks that drive the fixed-step loop (Real-time controller issue): CLOCK_MONOTONIC with
// absolute sleeps for deployment, a virtual clock that advances only when told for lockstep
// with the simulator; and the periodic timer that keeps the loop on its grid t0 + k·period.
// Everything here is noexcept and allocation-free.
#pragma once

#include <cstdint>

namespace ilcan::rt {

//! How a sleep ended.
enum class SleepStatus : std::uint8_t {
  kOk = 0,  //!< slept until the deadline
  kLate,    //!< the deadline had already passed when called: returned at once (an overrun)
  kError,   //!< the clock failed (not EINTR, which is retried): returned at once
};

//! The outcome of Clock::sleep_until().
struct Wake {
  SleepStatus status = SleepStatus::kOk;  //!< how the sleep ended
  std::int64_t deadline_ns = 0;           //!< the time asked for [ns]
  std::int64_t woke_ns = 0;               //!< the clock on return [ns]
  //! Wake-up latency: how long after the deadline the caller runs again [ns] (≥ 0 unless
  //! kError; for kLate, how late the call itself was).
  [[nodiscard]] std::int64_t latency_ns() const noexcept { return woke_ns - deadline_ns; }
};

//! The loop's time source. Times are nanoseconds on the clock's own axis.
class Clock {
 public:
  Clock() = default;
  Clock(const Clock&) = delete;
  Clock& operator=(const Clock&) = delete;
  virtual ~Clock() = default;

  //! Current time [ns].
  [[nodiscard]] virtual std::int64_t now_ns() noexcept = 0;
  //! Blocks until the clock reads at least deadline_ns [ns]; never a relative sleep.
  virtual Wake sleep_until(std::int64_t deadline_ns) noexcept = 0;
};

//! CLOCK_MONOTONIC; sleep_until() is clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME), retried
//! on EINTR with the same absolute deadline, so a signal neither shortens nor stretches the
//! period and nothing drifts.
class MonotonicClock final : public Clock {
 public:
  [[nodiscard]] std::int64_t now_ns() noexcept override;
  Wake sleep_until(std::int64_t deadline_ns) noexcept override;
  //! The last sleep_until() outcome (its latency_ns() is the last wake-up latency).
  [[nodiscard]] const Wake& last_wake() const noexcept { return last_; }

 private:
  Wake last_{};
};

//! Time that advances only when told: by sleep_until() (the loop's "wait for the period"
//! jumps straight to the deadline, zero latency), or by advance_by()/advance_to() (a test that
//! models execution time, or a harness). Never goes backwards. Bit-for-bit repeatable.
//!
//! For lockstep, a listener is called on every advance with the old and new time, before the
//! advance returns, so a simulator can run up to the new time on the caller's thread.
class VirtualClock final : public Clock {
 public:
  //! Called with (context, from_ns, to_ns) on every advance; must not throw.
  using Listener = void (*)(void* context, std::int64_t from_ns, std::int64_t to_ns) noexcept;

  explicit VirtualClock(std::int64_t start_ns = 0) noexcept : now_(start_ns) {}

  [[nodiscard]] std::int64_t now_ns() noexcept override { return now_; }
  //! Advances to deadline_ns at once (kOk, latency 0); a deadline in the past is kLate and
  //! leaves the time alone.
  Wake sleep_until(std::int64_t deadline_ns) noexcept override;

  //! Advances by dt_ns ≥ 0 [ns]; false (and no change) for a negative step.
  bool advance_by(std::int64_t dt_ns) noexcept;
  //! Advances to t_ns [ns]; false (and no change) when t_ns is in the past.
  bool advance_to(std::int64_t t_ns) noexcept;

  //! Sets (or, with nullptr, clears) the listener. Not while another thread uses the clock.
  void set_listener(Listener fn, void* context) noexcept {
    listener_ = fn;
    context_ = context;
  }

 private:
  std::int64_t now_;  //!< [ns]
  Listener listener_ = nullptr;
  void* context_ = nullptr;
};

//! What to do when the loop comes back after its next deadline.
enum class OverrunPolicy : std::uint8_t {
  //! Keep the phase: run at once, and if whole periods were missed, drop them so the next
  //! deadline is the next grid point in the future (the bus never sees a burst of cycles).
  kSkip = 0,
  //! Run the missed cycles back to back until the loop is on time again.
  kCatchUp,
};

//! One cycle of PeriodicTimer::wait().
struct Tick {
  std::uint64_t cycle = 0;       //!< index of this cycle, 0-based
  std::int64_t deadline_ns = 0;  //!< this cycle's grid point t0 + k·period [ns]
  std::int64_t woke_ns = 0;      //!< when the loop ran again [ns]
  std::int64_t latency_ns = 0;   //!< woke − deadline [ns]
  std::int64_t period_ns = -1;   //!< woke − previous woke [ns]; −1 on the first cycle
  std::uint32_t skipped = 0;     //!< grid points after this one dropped: woke past them (kSkip)
  SleepStatus status = SleepStatus::kOk;  //!< of the sleep; kLate = this cycle overran
};

//! The loop's wait: deadline_{k+1} = deadline_k + period, slept to with absolute sleeps.
class PeriodicTimer {
 public:
  //! @param period_ns  the control period [ns], > 0 (a non-positive period is taken as 1 ns)
  //! @param first_deadline_ns  the grid origin t0 [ns], the deadline of cycle 0
  PeriodicTimer(Clock& clock, std::int64_t period_ns, std::int64_t first_deadline_ns,
                OverrunPolicy policy = OverrunPolicy::kSkip) noexcept
      : clock_(&clock),
        period_(period_ns > 0 ? period_ns : 1),
        next_(first_deadline_ns),
        policy_(policy) {}

  //! Sleeps until the next grid point and returns that cycle's timing.
  Tick wait() noexcept;

  [[nodiscard]] std::int64_t period_ns() const noexcept { return period_; }
  [[nodiscard]] std::int64_t next_deadline_ns() const noexcept { return next_; }
  [[nodiscard]] std::uint64_t cycles() const noexcept { return cycle_; }
  [[nodiscard]] std::uint64_t skipped_total() const noexcept { return skipped_total_; }
  [[nodiscard]] Clock& clock() const noexcept { return *clock_; }

 private:
  Clock* clock_;
  std::int64_t period_;  //!< [ns]
  std::int64_t next_;    //!< next deadline [ns]
  OverrunPolicy policy_;
  std::uint64_t cycle_ = 0;          //!< cycles returned so far
  std::int64_t last_woke_ = 0;       //!< [ns]
  std::uint64_t skipped_total_ = 0;  //!< grid points dropped so far
};

}  // namespace ilcan::rt
