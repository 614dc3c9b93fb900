// The SPSC ring: capacity rules, full/empty, order across wrap-around, drop counting, and two
// threads moving millions of items without loss or reordering. Also run under ThreadSanitizer
// (ctest -L tsan in an ILCAN_TSAN=ON build; see tests/rt_alloc/CMakeLists.txt).
#include "ilcan/rt/spsc_ring.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cstdint>
#include <span>
#include <stdexcept>
#include <string>
#include <thread>
#include <type_traits>
#include <utility>
#include <vector>

#include "test_options.hpp"

using ilcan::rt::SpscRing;

namespace {

//! An item whose fields must arrive together: a torn copy breaks the check.
struct Item {
  std::uint64_t seq = 0;
  std::uint64_t check = 0;
  std::array<std::uint8_t, 16> payload{};
};

Item make_item(std::uint64_t seq) {
  Item it;
  it.seq = seq;
  it.check = seq * 0x9E3779B97F4A7C15ULL ^ 0xA5A5A5A5A5A5A5A5ULL;
  for (std::size_t i = 0; i < it.payload.size(); ++i)
    it.payload[i] = static_cast<std::uint8_t>(seq + i);
  return it;
}

bool intact(const Item& it) {
  if (it.check != (it.seq * 0x9E3779B97F4A7C15ULL ^ 0xA5A5A5A5A5A5A5A5ULL)) return false;
  for (std::size_t i = 0; i < it.payload.size(); ++i)
    if (it.payload[i] != static_cast<std::uint8_t>(it.seq + i)) return false;
  return true;
}

static_assert(noexcept(std::declval<SpscRing<Item>&>().try_push(Item{})));
static_assert(noexcept(std::declval<SpscRing<Item>&>().try_pop(std::declval<Item&>())));
static_assert(noexcept(std::declval<SpscRing<Item>&>().pop_into(std::span<Item>{})));
static_assert(noexcept(std::declval<const SpscRing<Item>&>().dropped()));

TEST(SpscRing, CapacityMustBeAPowerOfTwo) {
  for (const std::size_t bad : {0UL, 1UL, 3UL, 6UL, 1000UL}) {
    try {
      SpscRing<int> r(bad);
      FAIL() << bad;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(
          std::string(e.what()).find("expected a capacity that is a power of two >= 2, found " +
                                     std::to_string(bad)),
          std::string::npos)
          << e.what();
    }
  }
  EXPECT_EQ(SpscRing<int>(2).capacity(), 2U);
  EXPECT_EQ(SpscRing<int>(1024).capacity(), 1024U);
}

TEST(SpscRing, FullRefusesAndCountsEmptyRefuses) {
  SpscRing<int> r(8);
  int out = -1;
  EXPECT_FALSE(r.try_pop(out));
  EXPECT_EQ(out, -1);
  EXPECT_TRUE(r.empty_approx());
  for (int i = 0; i < 8; ++i) EXPECT_TRUE(r.try_push(i));
  EXPECT_EQ(r.size_approx(), 8U);
  EXPECT_FALSE(r.try_push(100));
  EXPECT_FALSE(r.try_push(101));
  EXPECT_EQ(r.dropped(), 2U);
  EXPECT_EQ(r.pushed(), 8U);
  for (int i = 0; i < 8; ++i) {
    ASSERT_TRUE(r.try_pop(out));
    EXPECT_EQ(out, i);
  }
  EXPECT_FALSE(r.try_pop(out));
  EXPECT_TRUE(r.try_push(7));  // room again
  EXPECT_EQ(r.dropped(), 2U);
}

TEST(SpscRing, KeepsOrderAcrossWrapAroundWithVaryingFill) {
  SpscRing<std::uint64_t> r(16);
  std::uint64_t next_in = 0;
  std::uint64_t next_out = 0;
  for (int round = 0; round < 10'000; ++round) {
    const int push = round % 17;  // 0..16: sometimes fills it exactly
    for (int i = 0; i < push; ++i)
      if (r.try_push(next_in)) ++next_in;
    const int pop = (round * 7) % 17;
    std::uint64_t v = 0;
    for (int i = 0; i < pop && r.try_pop(v); ++i) ASSERT_EQ(v, next_out++);
  }
  std::uint64_t v = 0;
  while (r.try_pop(v)) ASSERT_EQ(v, next_out++);
  EXPECT_EQ(next_out, next_in);
  EXPECT_EQ(r.pushed(), next_in);
}

TEST(SpscRing, PopIntoTakesWhatIsThereInOrder) {
  SpscRing<int> r(8);
  std::array<int, 5> buf{};
  EXPECT_EQ(r.pop_into(buf), 0U);
  for (int i = 0; i < 7; ++i) ASSERT_TRUE(r.try_push(i));
  EXPECT_EQ(r.pop_into(buf), 5U);
  EXPECT_EQ(buf, (std::array<int, 5>{0, 1, 2, 3, 4}));
  for (int i = 7; i < 13; ++i) ASSERT_TRUE(r.try_push(i));  // wraps
  EXPECT_EQ(r.pop_into(buf), 5U);
  EXPECT_EQ(buf, (std::array<int, 5>{5, 6, 7, 8, 9}));
  EXPECT_EQ(r.pop_into(std::span<int>(buf).first(2)), 2U);
  EXPECT_EQ(r.pop_into(buf), 1U);
  EXPECT_EQ(buf[0], 12);
}

std::uint64_t items_for_threads() {
  // Millions by default; --count scales it (count 1000 = 2 million).
  return std::max<std::uint64_t>(ilcan::test::count(), 1000) * 2000;
}

void lossless_transfer(std::size_t capacity, bool batched, std::uint64_t n) {
  SpscRing<Item> r(capacity);
  std::uint64_t refused = 0;
  std::thread producer([&] {
    for (std::uint64_t s = 0; s < n;) {
      if (r.try_push(make_item(s))) {
        ++s;
      } else {
        ++refused;
        std::this_thread::yield();
      }
    }
  });
  std::uint64_t expected = 0;
  std::uint64_t bad = 0;
  std::array<Item, 64> batch{};
  while (expected < n) {
    std::size_t got = 0;
    if (batched) {
      got = r.pop_into(batch);
    } else if (r.try_pop(batch[0])) {
      got = 1;
    }
    if (got == 0) {
      std::this_thread::yield();
      continue;
    }
    for (std::size_t i = 0; i < got; ++i) {
      if (batch[i].seq != expected || !intact(batch[i])) ++bad;
      ++expected;
    }
  }
  producer.join();
  Item extra;
  EXPECT_FALSE(r.try_pop(extra)) << "more items than were pushed";
  EXPECT_EQ(bad, 0U) << "items out of order or torn";
  EXPECT_EQ(r.pushed(), n);
  EXPECT_EQ(r.dropped(), refused);  // every refused push counted, none lost
}

TEST(SpscRing, TwoThreadsMoveMillionsInOrderWithoutLoss) {
  lossless_transfer(1024, false, items_for_threads());
}
// Full and empty almost every item: the index handover is exercised hardest.
TEST(SpscRing, TwoThreadsTinyRingBatchedPops) {
  lossless_transfer(4, true, items_for_threads() / 10);
}

TEST(SpscRing, LossyProducerCountsEveryDrop) {
  // The real-time side never retries: what does not fit is dropped and counted. What arrives
  // is in order; arrived + dropped = offered.
  const std::uint64_t n = items_for_threads() / 4;
  SpscRing<Item> r(64);
  std::atomic<bool> done{false};
  std::thread producer([&] {
    for (std::uint64_t s = 0; s < n; ++s) (void)r.try_push(make_item(s));
    done.store(true, std::memory_order_release);
  });
  std::uint64_t received = 0;
  std::uint64_t last = 0;
  bool first = true;
  std::uint64_t bad = 0;
  Item it;
  for (;;) {
    const bool finished = done.load(std::memory_order_acquire);
    if (r.try_pop(it)) {
      if ((!first && it.seq <= last) || !intact(it)) ++bad;
      first = false;
      last = it.seq;
      ++received;
      continue;
    }
    if (finished) break;  // empty after every push happened: drained
    std::this_thread::yield();
  }
  producer.join();
  EXPECT_EQ(bad, 0U);
  EXPECT_EQ(received + r.dropped(), n);
  EXPECT_EQ(r.pushed(), received);
}

}  // namespace
