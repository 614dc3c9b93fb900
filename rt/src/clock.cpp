#include "ilcan/rt/clock.hpp"

#include <time.h>

#include <cerrno>

namespace ilcan::rt {
namespace {

constexpr std::int64_t kNsPerS = 1'000'000'000;

std::int64_t monotonic_ns() noexcept {
  timespec ts{};
  ::clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * kNsPerS + ts.tv_nsec;
}

}  // namespace

std::int64_t MonotonicClock::now_ns() noexcept { return monotonic_ns(); }

Wake MonotonicClock::sleep_until(std::int64_t deadline_ns) noexcept {
  Wake w;
  w.deadline_ns = deadline_ns;
  const std::int64_t now = monotonic_ns();
  if (deadline_ns < now) {
    w.status = SleepStatus::kLate;
    w.woke_ns = now;
    last_ = w;
    return w;
  }
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(deadline_ns / kNsPerS);
  ts.tv_nsec = static_cast<long>(deadline_ns % kNsPerS);
  int rc = 0;
  // Absolute: an EINTR retry sleeps to the same deadline, so signals cannot cause drift.
  while ((rc = ::clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr)) == EINTR) {
  }
  w.status = rc == 0 ? SleepStatus::kOk : SleepStatus::kError;
  w.woke_ns = monotonic_ns();
  last_ = w;
  return w;
}

Wake VirtualClock::sleep_until(std::int64_t deadline_ns) noexcept {
  Wake w;
  w.deadline_ns = deadline_ns;
  if (deadline_ns < now_) {
    w.status = SleepStatus::kLate;
  } else {
    (void)advance_to(deadline_ns);
  }
  w.woke_ns = now_;
  return w;
}

bool VirtualClock::advance_by(std::int64_t dt_ns) noexcept {
  if (dt_ns < 0) return false;
  return advance_to(now_ + dt_ns);
}

bool VirtualClock::advance_to(std::int64_t t_ns) noexcept {
  if (t_ns < now_) return false;
  const std::int64_t from = now_;
  now_ = t_ns;
  if (listener_ != nullptr && t_ns != from) listener_(context_, from, t_ns);
  return true;
}

Tick PeriodicTimer::wait() noexcept {
  const Wake w = clock_->sleep_until(next_);
  Tick t;
  t.cycle = cycle_;
  t.deadline_ns = next_;
  t.woke_ns = w.woke_ns;
  t.latency_ns = w.latency_ns();
  t.period_ns = cycle_ == 0 ? -1 : w.woke_ns - last_woke_;
  t.status = w.status;
  last_woke_ = w.woke_ns;
  ++cycle_;
  next_ += period_;
  if (policy_ == OverrunPolicy::kSkip && w.woke_ns >= next_) {
    // Woke past the next grid point(s) as well: drop them, keep the phase.
    const std::int64_t missed = (w.woke_ns - next_) / period_ + 1;
    next_ += missed * period_;
    t.skipped = static_cast<std::uint32_t>(missed);
    skipped_total_ += static_cast<std::uint64_t>(missed);
  }
  return t;
}

}  // namespace ilcan::rt
