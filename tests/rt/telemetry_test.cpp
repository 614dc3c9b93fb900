// Cycle telemetry: exact statistics and histogram bins for known samples, the overrun rules,
// and the text report; fed from a virtual-clock loop for a deterministic run.
#include "ilcan/rt/telemetry.hpp"

#include <gtest/gtest.h>

#include <cstdint>
#include <string>
#include <type_traits>
#include <utility>

#include "ilcan/rt/clock.hpp"

using namespace ilcan::rt;

namespace {

static_assert(noexcept(std::declval<CycleTelemetry&>().record(CycleTiming{})));
static_assert(noexcept(std::declval<Distribution&>().add(0)));
static_assert(std::is_trivially_copyable_v<CycleTelemetry>);  // a snapshot is a memcpy

TEST(Distribution, StatisticsAndBinsOfKnownSamples) {
  Distribution d(0, 1000);  // 1 us bins over [0, 1 ms)
  EXPECT_EQ(d.count(), 0U);
  EXPECT_EQ(d.mean_ns(), 0.0);
  EXPECT_EQ(d.quantile_ns(0.5), 0);
  for (const std::int64_t v : {1500, 2500, 2999, 999'999, 1'000'000, 7'000'000, -5}) d.add(v);
  EXPECT_EQ(d.count(), 7U);
  EXPECT_EQ(d.min_ns(), -5);
  EXPECT_EQ(d.max_ns(), 7'000'000);
  EXPECT_DOUBLE_EQ(d.mean_ns(), (1500.0 + 2500 + 2999 + 999'999 + 1'000'000 + 7'000'000 - 5) / 7);
  EXPECT_EQ(d.bin(1), 1U);
  EXPECT_EQ(d.bin(2), 2U);
  EXPECT_EQ(d.bin(999), 1U);
  EXPECT_EQ(d.underflow(), 1U);
  EXPECT_EQ(d.overflow(), 2U);  // 1 ms is the first value past the last bin
  std::uint64_t total = d.underflow() + d.overflow();
  for (std::size_t b = 0; b < Distribution::kBins; ++b) total += d.bin(b);
  EXPECT_EQ(total, d.count());
  EXPECT_EQ(d.bin(Distribution::kBins), 0U);  // out of range reads 0
}

TEST(Distribution, QuantilesAreUpperBinEdges) {
  Distribution d(0, 1000);
  for (int i = 0; i < 990; ++i) d.add(10'500);  // bin [10, 11) us
  for (int i = 0; i < 9; ++i) d.add(50'100);    // bin [50, 51) us
  d.add(2'000'000);                             // overflow
  EXPECT_EQ(d.quantile_ns(0.5), 11'000);
  EXPECT_EQ(d.quantile_ns(0.99), 11'000);
  EXPECT_EQ(d.quantile_ns(0.995), 51'000);
  EXPECT_EQ(d.quantile_ns(0.9999), 2'000'000);  // in overflow: the max
  EXPECT_EQ(d.quantile_ns(1.0), 2'000'000);
  EXPECT_EQ(d.quantile_ns(0.0), 10'500);
  d.clear();
  EXPECT_EQ(d.count(), 0U);
  EXPECT_EQ(d.bin(10), 0U);
  EXPECT_EQ(d.bin_ns(), 1000);
}

TEST(CycleTelemetry, PeriodHistogramIsCentredOnTheNominalPeriod) {
  CycleTelemetry t(1'000'000);
  EXPECT_EQ(t.period().origin_ns(), 500'000);
  EXPECT_EQ(t.period().bin_ns(), 1000);
  EXPECT_EQ(t.latency().origin_ns(), 0);
  EXPECT_EQ(t.exec().bin_ns(), 1000);
  (void)t.record({-1, 2000, 7000, 0});  // first cycle: no period
  (void)t.record({1'000'400, 2000, 7000, 0});
  EXPECT_EQ(t.period().count(), 1U);
  EXPECT_EQ(t.period().bin(500), 1U);  // [1000, 1001) us
  EXPECT_EQ(t.latency().bin(7), 2U);
  EXPECT_EQ(t.exec().bin(2), 2U);
  CycleTelemetry fast(250'000);  // 4 kHz: 250 ns bins over [125, 375) us
  EXPECT_EQ(fast.period().origin_ns(), 125'000);
  EXPECT_EQ(fast.period().bin_ns(), 250);
}

TEST(CycleTelemetry, OverrunsAndConsecutiveOverrunsAreCounted) {
  CycleTelemetry t(1'000'000);
  EXPECT_FALSE(t.record({-1, 100'000, 900'000, 0}));  // ends exactly at the next deadline
  EXPECT_TRUE(t.record({1'000'000, 100'001, 900'000, 0}));
  EXPECT_TRUE(t.record({1'000'000, 10, 3'300'000, 0}));  // VM-class latency
  EXPECT_TRUE(t.record({1'000'000, 10, 10, 2}));         // grid points skipped
  EXPECT_EQ(t.consecutive_overruns(), 3U);
  EXPECT_FALSE(t.record({1'000'000, 10, 10, 0}));
  EXPECT_EQ(t.consecutive_overruns(), 0U);
  EXPECT_TRUE(t.record({1'000'000, 2'000'000, 10, 0}));
  EXPECT_EQ(t.overruns(), 4U);
  EXPECT_EQ(t.max_consecutive_overruns(), 3U);
  EXPECT_EQ(t.consecutive_overruns(), 1U);
  EXPECT_EQ(t.skipped(), 2U);
  EXPECT_EQ(t.cycles(), 6U);
  t.clear();
  EXPECT_EQ(t.cycles(), 0U);
  EXPECT_EQ(t.overruns(), 0U);
  EXPECT_EQ(t.latency().count(), 0U);
}

TEST(CycleTelemetry, VirtualLoopGivesExactFiguresAndAReport) {
  VirtualClock clock;
  PeriodicTimer timer(clock, 1'000'000, 0);
  CycleTelemetry tel(1'000'000);
  for (int k = 0; k < 1000; ++k) {
    const Tick tick = timer.wait();
    // Work of 20 us, but 1.5 ms once at cycle 500 (an overrun that skips no grid point... it
    // overruns the 501 ms deadline by 0.5 ms).
    const std::int64_t work = k == 500 ? 1'500'000 : 20'000;
    (void)clock.advance_by(work);
    (void)tel.record(
        {tick.period_ns, clock.now_ns() - tick.woke_ns, tick.latency_ns, tick.skipped});
  }
  EXPECT_EQ(tel.cycles(), 1000U);
  EXPECT_EQ(tel.overruns(),
            1U);  // cycle 500; cycle 501 woke late (latency 0.5 ms) but ends in time
  EXPECT_EQ(tel.exec().max_ns(), 1'500'000);
  EXPECT_EQ(tel.exec().min_ns(), 20'000);
  EXPECT_EQ(tel.latency().max_ns(), 500'000);
  EXPECT_EQ(tel.latency().min_ns(), 0);
  EXPECT_EQ(tel.period().min_ns(), 500'000);    // 501.5 ms -> 502 ms
  EXPECT_EQ(tel.period().max_ns(), 1'500'000);  // 500 ms -> 501.5 ms
  EXPECT_EQ(tel.period().count(), 999U);
  EXPECT_DOUBLE_EQ(tel.period().mean_ns(), 999.0 * 1'000'000 / 999);  // no drift on the grid

  const std::string r = format_report(tel);
  EXPECT_NE(
      r.find("cycles: 1000 at 1000.0 us; overruns: 1 (max 1 consecutive); skipped grid points: 0"),
      std::string::npos)
      << r;
  EXPECT_NE(r.find("[us]           min      mean       p50       p99     p99.9       max"),
            std::string::npos)
      << r;
  EXPECT_NE(r.find("exec          20.0      21.5      21.0      21.0      21.0    1500.0"),
            std::string::npos)
      << r;
  EXPECT_NE(r.find("latency histogram (1 us bins, non-empty ones, [lo, hi) us: count):\n  [0, 1): "
                   "999 [500, 501): 1\n"),
            std::string::npos)
      << r;
  EXPECT_NE(r.find("exec histogram"), std::string::npos);
  EXPECT_NE(r.find(">=1000: 1"), std::string::npos) << r;  // the 1.5 ms execution
  EXPECT_EQ(format_report(tel, false).find("histogram"), std::string::npos);
  std::cout << r;
}

TEST(CycleTelemetry, EmptyReportSaysSo) {
  const std::string r = format_report(CycleTelemetry(1'000'000));
  EXPECT_NE(r.find("cycles: 0"), std::string::npos);
  EXPECT_NE(r.find("latency   (no samples)"), std::string::npos) << r;
}

}  // namespace
