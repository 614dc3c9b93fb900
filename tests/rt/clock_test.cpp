// Clocks and the periodic timer: the virtual clock is exact; the monotonic clock sleeps at least
// until the deadline (no tight timing is asserted: the VM may be late by milliseconds).
#include "ilcan/rt/clock.hpp"

#include <gtest/gtest.h>
#include <pthread.h>
#include <signal.h>

#include <atomic>
#include <chrono>
#include <cstdint>
#include <thread>
#include <type_traits>
#include <utility>
#include <vector>

using namespace ilcan::rt;

namespace {

constexpr std::int64_t kP = 1'000'000;  // 1 ms [ns]

static_assert(noexcept(std::declval<Clock&>().now_ns()));
static_assert(noexcept(std::declval<Clock&>().sleep_until(0)));
static_assert(noexcept(std::declval<PeriodicTimer&>().wait()));
static_assert(noexcept(std::declval<VirtualClock&>().advance_by(0)));

TEST(VirtualClock, AdvancesOnlyWhenToldAndExactly) {
  VirtualClock c(5);
  EXPECT_EQ(c.now_ns(), 5);
  EXPECT_EQ(c.now_ns(), 5);  // reading does not advance it
  const Wake w = c.sleep_until(1'000'005);
  EXPECT_EQ(w.status, SleepStatus::kOk);
  EXPECT_EQ(w.woke_ns, 1'000'005);
  EXPECT_EQ(w.latency_ns(), 0);
  EXPECT_EQ(c.now_ns(), 1'000'005);
  EXPECT_TRUE(c.advance_by(10));
  EXPECT_EQ(c.now_ns(), 1'000'015);
  EXPECT_FALSE(c.advance_by(-1));
  EXPECT_FALSE(c.advance_to(0));
  EXPECT_EQ(c.now_ns(), 1'000'015);
  EXPECT_TRUE(c.advance_to(2'000'000));
  EXPECT_EQ(c.now_ns(), 2'000'000);
  // A deadline now is on time; one in the past is late and does not move time.
  EXPECT_EQ(c.sleep_until(2'000'000).status, SleepStatus::kOk);
  const Wake late = c.sleep_until(1'999'000);
  EXPECT_EQ(late.status, SleepStatus::kLate);
  EXPECT_EQ(late.latency_ns(), 1'000);
  EXPECT_EQ(c.now_ns(), 2'000'000);
}

struct Recorder {
  std::vector<std::pair<std::int64_t, std::int64_t>> steps;
  static void on_advance(void* self, std::int64_t from, std::int64_t to) noexcept {
    static_cast<Recorder*>(self)->steps.emplace_back(from, to);
  }
};

TEST(VirtualClock, ListenerSeesEveryAdvanceForLockstep) {
  VirtualClock c;
  Recorder r;
  c.set_listener(&Recorder::on_advance, &r);
  (void)c.sleep_until(kP);
  (void)c.advance_by(300);
  (void)c.advance_by(0);  // no time passes: not reported
  (void)c.sleep_until(2 * kP);
  (void)c.sleep_until(kP);  // late: no advance
  ASSERT_EQ(r.steps.size(), 3U);
  EXPECT_EQ(r.steps[0], std::make_pair(std::int64_t{0}, kP));
  EXPECT_EQ(r.steps[1], std::make_pair(kP, kP + 300));
  EXPECT_EQ(r.steps[2], std::make_pair(kP + 300, 2 * kP));
  c.set_listener(nullptr, nullptr);
  (void)c.advance_by(1);
  EXPECT_EQ(r.steps.size(), 3U);
}

TEST(PeriodicTimer, VirtualLoopRunsExactlyOnTheGrid) {
  VirtualClock c(123);
  PeriodicTimer timer(c, kP, 1'000'123);
  for (std::uint64_t k = 0; k < 10'000; ++k) {
    const Tick t = timer.wait();
    ASSERT_EQ(t.cycle, k);
    ASSERT_EQ(t.deadline_ns, 1'000'123 + static_cast<std::int64_t>(k) * kP);
    ASSERT_EQ(t.woke_ns, t.deadline_ns);
    ASSERT_EQ(t.latency_ns, 0);
    ASSERT_EQ(t.period_ns, k == 0 ? -1 : kP);
    ASSERT_EQ(t.status, SleepStatus::kOk);
    (void)c.advance_by(250'000);  // the cycle's work, well within the period
  }
  EXPECT_EQ(timer.cycles(), 10'000U);
  EXPECT_EQ(timer.skipped_total(), 0U);
}

TEST(PeriodicTimer, OverrunSkipsWholePeriodsAndKeepsThePhase) {
  VirtualClock c;
  PeriodicTimer timer(c, kP, 0, OverrunPolicy::kSkip);
  (void)timer.wait();             // cycle 0 at 0
  (void)c.advance_by(1'200'000);  // works 1.2 periods: misses the deadline at 1 ms
  Tick t = timer.wait();          // cycle 1, late
  EXPECT_EQ(t.status, SleepStatus::kLate);
  EXPECT_EQ(t.deadline_ns, kP);
  EXPECT_EQ(t.latency_ns, 200'000);
  EXPECT_EQ(t.skipped, 0U);       // woke before the 2 ms grid point: nothing dropped
  (void)c.advance_by(2'500'000);  // now at 3.7 ms: grid points 2 and 3 ms have passed
  t = timer.wait();               // cycle 2 (deadline 2 ms), woke at 3.7 ms
  EXPECT_EQ(t.status, SleepStatus::kLate);
  EXPECT_EQ(t.deadline_ns, 2 * kP);
  EXPECT_EQ(t.skipped, 1U);  // 3 ms dropped
  EXPECT_EQ(timer.next_deadline_ns(), 4 * kP);
  t = timer.wait();
  EXPECT_EQ(t.status, SleepStatus::kOk);
  EXPECT_EQ(t.deadline_ns, 4 * kP);  // back on the original grid
  EXPECT_EQ(t.woke_ns, 4 * kP);
  EXPECT_EQ(t.period_ns, 4 * kP - 3'700'000);
  EXPECT_EQ(timer.skipped_total(), 1U);
}

TEST(PeriodicTimer, CatchUpRunsTheMissedCyclesBackToBack) {
  VirtualClock c;
  PeriodicTimer timer(c, kP, 0, OverrunPolicy::kCatchUp);
  (void)timer.wait();
  (void)c.advance_by(3'500'000);
  for (std::int64_t k = 1; k <= 3; ++k) {
    const Tick t = timer.wait();
    EXPECT_EQ(t.status, SleepStatus::kLate);
    EXPECT_EQ(t.deadline_ns, k * kP);
    EXPECT_EQ(t.woke_ns, 3'500'000);
    EXPECT_EQ(t.skipped, 0U);
  }
  const Tick t = timer.wait();
  EXPECT_EQ(t.status, SleepStatus::kOk);
  EXPECT_EQ(t.deadline_ns, 4 * kP);
}

TEST(MonotonicClock, IsMonotonicAndSleepsAtLeastUntilTheDeadline) {
  MonotonicClock c;
  std::int64_t prev = c.now_ns();
  for (int i = 0; i < 1000; ++i) {
    const std::int64_t now = c.now_ns();
    ASSERT_GE(now, prev);
    prev = now;
  }
  for (int i = 0; i < 5; ++i) {
    const std::int64_t deadline = c.now_ns() + 2 * kP;
    const Wake w = c.sleep_until(deadline);
    EXPECT_EQ(w.status, SleepStatus::kOk);
    EXPECT_EQ(w.deadline_ns, deadline);
    EXPECT_GE(w.woke_ns, deadline);
    EXPECT_GE(c.now_ns(), deadline);
    EXPECT_GE(w.latency_ns(), 0);
    EXPECT_EQ(c.last_wake().woke_ns, w.woke_ns);
  }
  const std::int64_t past = c.now_ns() - kP;
  const Wake late = c.sleep_until(past);
  EXPECT_EQ(late.status, SleepStatus::kLate);
  EXPECT_GE(late.latency_ns(), kP);
}

TEST(MonotonicClock, PeriodicTimerNeverWakesEarlyAndStaysOnItsGrid) {
  MonotonicClock c;
  const std::int64_t t0 = c.now_ns() + kP;
  PeriodicTimer timer(c, kP, t0);
  for (int k = 0; k < 50; ++k) {
    const Tick t = timer.wait();
    // On a loaded VM cycles may be late (and then skipped); never early, always on the grid.
    ASSERT_GE(t.woke_ns, t.deadline_ns);
    ASSERT_EQ((t.deadline_ns - t0) % kP, 0);
    ASSERT_GE(t.latency_ns, 0);
  }
}

std::atomic<int> g_signals{0};
void on_signal(int) { g_signals.fetch_add(1, std::memory_order_relaxed); }

TEST(MonotonicClock, SignalsDoNotShortenTheSleep) {
  struct sigaction sa {};
  sa.sa_handler = &on_signal;
  sigemptyset(&sa.sa_mask);
  sa.sa_flags = 0;  // no SA_RESTART: clock_nanosleep returns EINTR
  struct sigaction old {};
  ASSERT_EQ(::sigaction(SIGUSR1, &sa, &old), 0);
  const pthread_t self = ::pthread_self();
  std::atomic<bool> stop{false};
  std::thread pest([&] {
    while (!stop.load()) {
      ::pthread_kill(self, SIGUSR1);
      std::this_thread::sleep_for(std::chrono::microseconds(500));
    }
  });
  MonotonicClock c;
  g_signals.store(0);
  const std::int64_t deadline = c.now_ns() + 30 * kP;
  const Wake w = c.sleep_until(deadline);
  stop.store(true);
  pest.join();
  ::sigaction(SIGUSR1, &old, nullptr);
  EXPECT_EQ(w.status, SleepStatus::kOk);
  EXPECT_GE(w.woke_ns, deadline);
  EXPECT_GT(g_signals.load(), 0) << "no signal arrived during the sleep: the test proved nothing";
}

}  // namespace
