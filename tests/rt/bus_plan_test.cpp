// The per-cycle bus plan of a robot configuration and the budget check that refuses overload.
#include <gtest/gtest.h>

#include <stdexcept>
#include <string>

#include "ilcan/config/robot_config.hpp"
#include "ilcan/rt/bus_plan.hpp"

using namespace ilcan;

namespace {
const std::string kDir = std::string(ILCAN_SOURCE_DIR);

TEST(BusPlan, DefaultConfigurationFitsThreeClassicBuses) {
  const auto cfg = config::load_robot_config(kDir + "/config/default.yaml");
  const auto plan = rt::cycle_plan(cfg);
  ASSERT_EQ(plan.size(), 3U);
  // facts.md: three joints with SYNC = 745 us of 1000 us; the IMU bus 55 + 2 x 135 us; plus the
  // master heartbeat's 65 us (1 byte, worst-case stuffing) on every bus.
  EXPECT_DOUBLE_EQ(plan[0].load.busy_ns, 810'000.0);
  EXPECT_DOUBLE_EQ(plan[1].load.busy_ns, 810'000.0);
  EXPECT_DOUBLE_EQ(plan[2].load.busy_ns, 390'000.0);
  EXPECT_EQ(plan[0].frames.size(), 8U);
  EXPECT_EQ(plan[0].frames[7].id, 0x77FU);
  EXPECT_EQ(plan[0].frames[1].id, 0x201U);
  EXPECT_EQ(plan[0].frames[2].id, 0x181U);
  EXPECT_EQ(plan[2].frames[2].id, 0x294U);
  EXPECT_NO_THROW(rt::check_bus_budget(cfg));
}

TEST(BusPlan, FdVariantCarriesEverythingOnOneBus) {
  const auto cfg = config::load_robot_config(kDir + "/config/fd.yaml");
  const auto plan = rt::cycle_plan(cfg);
  ASSERT_EQ(plan.size(), 1U);
  EXPECT_EQ(plan[0].frames.size(), 16U);
  EXPECT_TRUE(plan[0].frames[1].fd());
  EXPECT_LT(plan[0].load.fraction, 0.85);
  EXPECT_NO_THROW(rt::check_bus_budget(cfg));
}

TEST(BusPlan, OverloadedBusIsRefusedWithFileLineAndFigures) {
  const auto cfg = config::load_robot_config(kDir + "/tests/data/overloaded.yaml");
  // 6 x (95 + 135) + 55 + 2 x 135 + 65 (the master heartbeat) = 1770 us.
  EXPECT_DOUBLE_EQ(rt::cycle_plan(cfg)[0].load.busy_ns, 1'770'000.0);
  try {
    rt::check_bus_budget(cfg);
    FAIL() << "expected the budget check to refuse";
  } catch (const config::ConfigError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("overloaded.yaml:5: buses[0] 'can0': one 1000 us cycle needs 1770.0 us of "
                     "the bus (177.0 %), over its load limit of 80 %"),
              std::string::npos)
        << m;
  }
}

// A configuration built in code (not through the loader) with a joint on a bus it does not have
// is refused with its name; it used to index past the plan (issue 15, reproducer 1).
TEST(BusPlan, AJointOnNoConfiguredBusIsRefusedNotReadPastThePlan) {
  auto cfg = config::load_robot_config(kDir + "/config/default.yaml");
  cfg.joints[2].bus = "";
  try {
    (void)rt::cycle_plan(cfg);
    FAIL() << "expected a refusal";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("joint j3 is on bus ''"), std::string::npos) << e.what();
  }
  EXPECT_THROW(rt::check_bus_budget(cfg), std::invalid_argument);
}

}  // namespace
