// No allocation on the real-time path of the control building blocks: every global operator new
// of this binary is counted while a LimitAlloc scope is open (in the spirit of Drake's
// LimitMalloc). Configure-time work (tables, ring slots, telemetry) runs outside it; inside,
// each block runs at least 100 000 times.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <memory>
#include <new>
#include <span>

#include "ilcan/control/pid.hpp"
#include "ilcan/control/table_player.hpp"
#include "ilcan/control/tables.hpp"
#include "ilcan/rt/clock.hpp"
#include "ilcan/rt/spsc_ring.hpp"
#include "ilcan/rt/telemetry.hpp"
#include "alloc_counter.hpp"
#include "test_options.hpp"

namespace {
using ilcan::test::LimitAlloc;
}  // namespace

namespace {

using namespace ilcan;

constexpr std::size_t kJoints = 6;

std::uint64_t calls() { return std::max<std::uint64_t>(ilcan::test::count() * 100, 100'000); }

//! A frame-sized trace record, as the loop would push for the trace writer.
struct TraceRecord {
  std::int64_t t_ns = 0;
  std::uint32_t id = 0;
  std::uint8_t len = 0;
  std::array<std::uint8_t, 64> data{};
};

//! Configure time: 6-joint tables of `samples` samples, a sine per joint.
control::Tables make_tables(std::size_t samples) {
  control::TablesHeader h;
  h.robot = "r";
  h.trajectory = "sine";
  h.sample_period_s = 1e-3;
  h.joints = kJoints;
  h.samples = samples;
  control::Tables t = control::Tables::zeros(h);
  for (std::size_t j = 0; j < samples; ++j)
    for (std::size_t i = 0; i < kJoints; ++i) {
      t.reference_rad[t.at(j, i)] =
          std::sin(1e-3 * static_cast<double>(j) + static_cast<double>(i));
      t.feedforward_Nm[t.at(j, i)] = 0.1 * t.reference_rad[t.at(j, i)];
    }
  return t;
}

TEST(RtAlloc, CounterSeesAnAllocation) {
  std::uint64_t n = 0;
  {
    LimitAlloc scope;
    void* p = ::operator new(24);  // a call, not a new-expression: cannot be elided
    ::operator delete(p);
    n = scope.count();
  }
  EXPECT_EQ(n, 1U);
}

TEST(RtAlloc, CounterSeesMallocCallocRealloc) {
  if (!ilcan::test::counts_malloc()) GTEST_SKIP() << "sanitizer build: its runtime owns malloc";
  std::uint64_t n = 0;
  {
    LimitAlloc scope;
    // volatile function pointers: the compiler may not elide a call it cannot see.
    void* (*volatile m)(std::size_t) = &std::malloc;
    void* (*volatile c)(std::size_t, std::size_t) = &std::calloc;
    void* (*volatile r)(void*, std::size_t) = &std::realloc;
    void* a = m(16);
    void* b = c(4, 8);
    a = r(a, 64);
    std::free(a);
    std::free(b);
    n = scope.count();
  }
  EXPECT_EQ(n, 3U);
}

TEST(RtAlloc, PidStepAllocatesNothing) {
  std::array<control::Pid, kJoints> pids;
  for (auto& p : pids) p = control::Pid(config::PidGains{3.37, 15.9, 0.143, 200, 6.0}, 1e-3, 36.0);
  const std::uint64_t n = calls();
  double sum = 0;
  std::uint64_t news = 0;
  {
    LimitAlloc scope;
    for (std::uint64_t k = 0; k < n; ++k) {
      const double r = std::sin(1e-3 * static_cast<double>(k));
      for (auto& p : pids) sum += p.step(r, 0.9 * r, 0.5);
      if (k % 1000 == 0) pids[0].reset();
    }
    (void)pids[1].step(NAN, 0, 0);  // the non-finite path too
    news = scope.count();
  }
  EXPECT_EQ(news, 0U);
  EXPECT_TRUE(std::isfinite(sum));
}

TEST(RtAlloc, TablePlayerStepAllocatesNothing) {
  const control::Tables tables = make_tables(20'000);
  control::TablePlayer player(tables.view());
  const std::uint64_t n = calls();
  double sum = 0;
  std::uint64_t news = 0;
  {
    LimitAlloc scope;
    for (std::uint64_t k = 0; k < n; ++k) {
      if (k == 1000) player.start();
      if (k % 50'000 == 49'999) player.rewind();
      const control::TableSample s = player.step();
      for (std::size_t i = 0; i < kJoints; ++i) sum += s.reference_rad[i] + s.feedforward_Nm[i];
    }
    news = scope.count();
  }
  EXPECT_EQ(news, 0U);
  EXPECT_NE(sum, 0.0);
}

TEST(RtAlloc, RingPushPopAllocatesNothing) {
  rt::SpscRing<TraceRecord> ring(256);
  const std::uint64_t n = calls();
  std::uint64_t popped = 0;
  std::uint64_t news = 0;
  std::array<TraceRecord, 32> batch{};
  {
    LimitAlloc scope;
    TraceRecord rec;
    for (std::uint64_t k = 0; k < n; ++k) {
      rec.t_ns = static_cast<std::int64_t>(k);
      rec.id = static_cast<std::uint32_t>(k & 0x7ff);
      // Ten frames a cycle, drained every 30 cycles: the ring overflows and counts drops.
      for (int f = 0; f < 10; ++f) (void)ring.try_push(rec);
      if (k % 30 == 0) {
        for (std::size_t got; (got = ring.pop_into(batch)) > 0;) popped += got;
      }
      TraceRecord one;
      if (ring.try_pop(one)) ++popped;
    }
    news = scope.count();
  }
  EXPECT_EQ(news, 0U);
  EXPECT_GT(popped, n);
  EXPECT_GT(ring.dropped(), 0U);
}

TEST(RtAlloc, TelemetryRecordAndClocksAllocateNothing) {
  auto tel = std::make_unique<rt::CycleTelemetry>(1'000'000);  // ~24 KB: not on the stack
  rt::VirtualClock clock;
  rt::PeriodicTimer timer(clock, 1'000'000, 0);
  rt::MonotonicClock mono;
  const std::uint64_t n = calls();
  std::uint64_t news = 0;
  std::int64_t t_sum = 0;
  {
    LimitAlloc scope;
    for (std::uint64_t k = 0; k < n; ++k) {
      const rt::Tick tick = timer.wait();
      (void)clock.advance_by(k % 997 == 0 ? 1'300'000 : 15'000);  // an overrun now and then
      (void)tel->record(
          {tick.period_ns, clock.now_ns() - tick.woke_ns, tick.latency_ns, tick.skipped});
      t_sum += mono.now_ns() & 1;
    }
    (void)mono.sleep_until(mono.now_ns() + 100'000);  // one real absolute sleep
    news = scope.count();
  }
  EXPECT_EQ(news, 0U);
  EXPECT_EQ(tel->cycles(), n);
  EXPECT_GT(tel->overruns(), 0U);
  EXPECT_GE(t_sum, 0);
}

// One cycle as the loop will run it: wait, play the table, six PIDs, push the trace, record.
TEST(RtAlloc, ComposedCycleAllocatesNothing) {
  const control::Tables tables = make_tables(5'000);
  control::TablePlayer player(tables.view());
  std::array<control::Pid, kJoints> pids;
  for (auto& p : pids) p = control::Pid(config::PidGains{2.0, 10.0, 0.1, 200, 4.0}, 1e-3, 24.0);
  rt::SpscRing<TraceRecord> ring(1024);
  auto tel = std::make_unique<rt::CycleTelemetry>(1'000'000);
  rt::VirtualClock clock;
  rt::PeriodicTimer timer(clock, 1'000'000, 0);
  std::array<double, kJoints> q_m{};  // plant: a first-order lag per joint [rad]
  std::array<double, kJoints> tau{};  // [Nm]
  const std::uint64_t n = calls();
  std::uint64_t news = 0;
  {
    LimitAlloc scope;
    for (std::uint64_t k = 0; k < n; ++k) {
      const rt::Tick tick = timer.wait();
      if (k == 100) player.start();
      const control::TableSample s = player.step();
      for (std::size_t i = 0; i < kJoints; ++i) {
        tau[i] = pids[i].step(s.reference_rad[i], q_m[i], s.feedforward_Nm[i]);
        q_m[i] += 0.01 * (s.reference_rad[i] - q_m[i]);
        TraceRecord rec;
        rec.t_ns = tick.woke_ns;
        rec.id = 0x200 + static_cast<std::uint32_t>(i);
        rec.len = 4;
        (void)ring.try_push(rec);
      }
      TraceRecord out;
      while (ring.try_pop(out)) {
      }
      (void)clock.advance_by(20'000);
      (void)tel->record(
          {tick.period_ns, clock.now_ns() - tick.woke_ns, tick.latency_ns, tick.skipped});
    }
    news = scope.count();
  }
  EXPECT_EQ(news, 0U);
  EXPECT_TRUE(player.done());
  EXPECT_EQ(tel->overruns(), 0U);
  EXPECT_EQ(ring.dropped(), 0U);
  EXPECT_TRUE(std::isfinite(tau[0]));
}

}  // namespace
