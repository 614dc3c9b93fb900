// The table player: holds sample 0 until start(), one sample per cycle, holds the final one.
#include "ilcan/control/table_player.hpp"

#include <gtest/gtest.h>

#include <cstddef>
#include <type_traits>
#include <utility>
#include <vector>

#include "ilcan/control/tables.hpp"

using ilcan::control::PlayerStatus;
using ilcan::control::TablePlayer;
using ilcan::control::Tables;
using ilcan::control::TablesHeader;
using ilcan::control::TablesView;

namespace {

static_assert(noexcept(std::declval<TablePlayer&>().step()));
static_assert(noexcept(std::declval<TablePlayer&>().start()));
static_assert(noexcept(std::declval<TablePlayer&>().rewind()));
static_assert(noexcept(TablePlayer(std::declval<const TablesView&>())));
static_assert(std::is_trivially_copyable_v<TablePlayer>);

// Sample j, joint i: reference 10 j + i [rad], feedforward -(10 j + i) [Nm].
struct Fixture {
  std::size_t n;
  std::size_t m;
  std::vector<double> ref;
  std::vector<double> ff;
  Fixture(std::size_t joints, std::size_t samples) : n(joints), m(samples) {
    for (std::size_t j = 0; j < m; ++j) {
      for (std::size_t i = 0; i < n; ++i) {
        ref.push_back(10.0 * static_cast<double>(j) + static_cast<double>(i));
        ff.push_back(-ref.back());
      }
    }
  }
  [[nodiscard]] TablesView view() const { return TablesView{n, m, 1e-3, ref, ff}; }
};

void expect_sample(const ilcan::control::TableSample& s, std::size_t j, std::size_t n) {
  ASSERT_EQ(s.index, j);
  ASSERT_EQ(s.reference_rad.size(), n);
  ASSERT_EQ(s.feedforward_Nm.size(), n);
  for (std::size_t i = 0; i < n; ++i) {
    EXPECT_EQ(s.reference_rad[i], 10.0 * static_cast<double>(j) + static_cast<double>(i));
    EXPECT_EQ(s.feedforward_Nm[i], -s.reference_rad[i]);
  }
}

TEST(TablePlayer, HoldsSampleZeroThenPlaysOnePerCycleThenHoldsTheLast) {
  const Fixture f(6, 50);
  TablePlayer p(f.view());
  ASSERT_TRUE(p.valid());
  EXPECT_EQ(p.samples(), 50U);
  for (int k = 0; k < 1000; ++k) {
    const auto s = p.step();
    expect_sample(s, 0, 6);
    EXPECT_EQ(s.status, PlayerStatus::kHolding);
    EXPECT_FALSE(p.done());
  }
  p.start();
  EXPECT_TRUE(p.started());
  for (std::size_t j = 0; j < 50; ++j) {
    const auto s = p.step();
    expect_sample(s, j, 6);
    EXPECT_EQ(p.index(), j);
    EXPECT_DOUBLE_EQ(p.time_s(), 1e-3 * static_cast<double>(j));
    EXPECT_EQ(s.status, j + 1 < 50 ? PlayerStatus::kPlaying : PlayerStatus::kFinished);
    EXPECT_EQ(p.done(), j == 49);
  }
  for (int k = 0; k < 1000; ++k) {
    const auto s = p.step();
    expect_sample(s, 49, 6);
    EXPECT_EQ(s.status, PlayerStatus::kFinished);
    EXPECT_TRUE(p.done());
  }
  p.start();  // idempotent: does not restart
  expect_sample(p.step(), 49, 6);
}

TEST(TablePlayer, TheSampleIsAViewOfTheStorageNotACopy) {
  const Fixture f(3, 4);
  TablePlayer p(f.view());
  const auto s = p.step();
  EXPECT_EQ(s.reference_rad.data(), f.ref.data());
  EXPECT_EQ(s.feedforward_Nm.data(), f.ff.data());
}

TEST(TablePlayer, SingleSampleTableFinishesOnItsFirstPlayedCycle) {
  const Fixture f(2, 1);
  TablePlayer p(f.view());
  EXPECT_EQ(p.step().status, PlayerStatus::kHolding);
  p.start();
  const auto s = p.step();
  expect_sample(s, 0, 2);
  EXPECT_EQ(s.status, PlayerStatus::kFinished);
  EXPECT_TRUE(p.done());
}

TEST(TablePlayer, RewindHoldsSampleZeroAgain) {
  const Fixture f(1, 10);
  TablePlayer p(f.view());
  p.start();
  for (int k = 0; k < 7; ++k) (void)p.step();
  p.rewind();
  EXPECT_FALSE(p.started());
  EXPECT_FALSE(p.done());
  expect_sample(p.step(), 0, 1);
  expect_sample(p.step(), 0, 1);
  p.start();
  expect_sample(p.step(), 0, 1);
  expect_sample(p.step(), 1, 1);
}

TEST(TablePlayer, InconsistentOrMissingViewIsInvalidAndPlaysNothing) {
  TablePlayer none;
  EXPECT_FALSE(none.valid());
  EXPECT_EQ(none.step().status, PlayerStatus::kInvalid);
  EXPECT_TRUE(none.step().reference_rad.empty());
  Fixture f(3, 4);
  TablesView v = f.view();
  v.samples = 5;  // spans hold 4 samples
  EXPECT_FALSE(TablePlayer(v).valid());
  v = f.view();
  v.feedforward_Nm = v.feedforward_Nm.first(11);
  EXPECT_FALSE(TablePlayer(v).valid());
  v = f.view();
  v.joints = 0;
  EXPECT_FALSE(TablePlayer(v).valid());
  v = f.view();
  v.joints = 5;  // 12 values are not a whole number of 5-joint samples
  v.samples = 2;
  EXPECT_FALSE(TablePlayer(v).valid());
  TablePlayer p(v);
  p.start();
  EXPECT_EQ(p.step().status, PlayerStatus::kInvalid);
  EXPECT_FALSE(p.done());
}

TEST(TablePlayer, PlaysTheViewOfTables) {
  TablesHeader h;
  h.robot = "r";
  h.trajectory = "t";
  h.sample_period_s = 1e-3;
  h.joints = 2;
  h.samples = 3;
  Tables t = Tables::zeros(h);
  for (std::size_t j = 0; j < 3; ++j) {
    for (std::size_t i = 0; i < 2; ++i) {
      t.reference_rad[t.at(j, i)] = static_cast<double>(j * 2 + i);
      t.feedforward_Nm[t.at(j, i)] = -static_cast<double>(j * 2 + i);
      t.r_q_rad[t.at(j, i)] = 99;  // not played
    }
  }
  TablePlayer p(t.view());
  p.start();
  for (std::size_t j = 0; j < 5; ++j) {
    const auto s = p.step();
    const std::size_t jj = j < 3 ? j : 2;
    EXPECT_EQ(s.reference_rad[1], static_cast<double>(jj * 2 + 1));
    EXPECT_EQ(s.feedforward_Nm[0], -static_cast<double>(jj * 2));
  }
}

}  // namespace
