// drivers::LoadWindows (trace report's bus load per 100 ms window): the loads of a trace in
// order, and bounded memory whatever the timestamps — a frame before the first one (which
// gave trace report a window index of -1) or a jump of years (an array sized from the span)
// is in no window and counted.
#include <gtest/gtest.h>

#include <cstdint>
#include <limits>
#include <vector>

#include "ilcan/drivers/load_windows.hpp"

using ilcan::drivers::LoadWindows;

namespace {

constexpr std::int64_t kMs = 1'000'000;

TEST(LoadWindows, BusyTimePerWindowTheLastOverItsOwnSpan) {
  LoadWindows w(100 * kMs);
  EXPECT_TRUE(w.add(1'000 * kMs, 10 * kMs));  // window 0
  EXPECT_TRUE(w.add(1'050 * kMs, 10 * kMs));  // window 0
  EXPECT_TRUE(w.add(1'120 * kMs, 30 * kMs));  // window 1
  EXPECT_TRUE(w.add(1'290 * kMs, 5 * kMs));   // window 2, 90 ms into it
  const std::vector<double> load = w.finish(10 * kMs);
  ASSERT_EQ(load.size(), 3U);
  EXPECT_DOUBLE_EQ(load[0], 0.2);
  EXPECT_DOUBLE_EQ(load[1], 0.3);
  EXPECT_DOUBLE_EQ(load[2], 0.05 * 100.0 / 90.0);
  EXPECT_EQ(w.start_ns(), 1'000 * kMs);
  EXPECT_EQ(w.outside(), 0U);
  // A last window shorter than min_last_ns says nothing: dropped.
  EXPECT_EQ(w.finish(95 * kMs).size(), 2U);
}

TEST(LoadWindows, AFrameBeforeTheFirstIsInNoWindow) {
  LoadWindows w(100 * kMs);
  EXPECT_TRUE(w.add(1'000 * kMs, 10 * kMs));
  EXPECT_TRUE(w.add(950 * kMs, 10 * kMs) == false);   // back 50 ms: window -1 once
  EXPECT_TRUE(w.add(850 * kMs, 10 * kMs) == false);   // back 150 ms: window -2
  EXPECT_TRUE(w.add(0, 10 * kMs) == false);           // back to the epoch
  EXPECT_TRUE(w.add(1'150 * kMs, 10 * kMs));
  EXPECT_EQ(w.outside(), 3U);
  EXPECT_EQ(w.before(), 3U);
  const std::vector<double> load = w.finish(10 * kMs);
  ASSERT_EQ(load.size(), 2U);
  EXPECT_DOUBLE_EQ(load[0], 0.1);
}

TEST(LoadWindows, AJumpOfYearsOrStampsPast2262AllocateNothing) {
  LoadWindows w(100 * kMs);
  EXPECT_TRUE(w.add(1'700'000'000'000 * kMs, 1 * kMs));
  const std::int64_t century = std::int64_t{100} * 365 * 24 * 3600 * 1000 * kMs;
  EXPECT_FALSE(w.add(1'700'000'000'000 * kMs + century, 1 * kMs));
  EXPECT_FALSE(w.add(std::numeric_limits<std::int64_t>::max(), 1 * kMs));  // saturated stamp
  // The last window that still counts, and the first that does not.
  const std::int64_t edge =
      1'700'000'000'000 * kMs + static_cast<std::int64_t>(LoadWindows::kMaxWindows) * 100 * kMs;
  EXPECT_FALSE(w.add(edge, 1 * kMs));
  EXPECT_EQ(w.outside(), 3U);
  EXPECT_EQ(w.before(), 0U);
  EXPECT_TRUE(w.finish(0).empty());  // one frame: a window of no length, no load
  EXPECT_TRUE(w.add(edge - 1, 1 * kMs));
  EXPECT_EQ(w.finish(0).size(), LoadWindows::kMaxWindows);
}

TEST(LoadWindows, NoFrameNoWindow) {
  const LoadWindows w(100 * kMs);
  EXPECT_TRUE(w.finish(10 * kMs).empty());
  EXPECT_EQ(w.start_ns(), -1);
}

}  // namespace
