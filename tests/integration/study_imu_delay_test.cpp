// The study's estimator compensates the configured delay of the preset's IMU
// (study::imu_delay_of): 4.77 ms on `real`, none on `ideal` and `paper`, and an explicit
// --imu-delay-ms wins (0: the paper's estimator, no shift).
#include <gtest/gtest.h>

#include "ilcan/sim/realism.hpp"
#include "ilcan/study/experiment.hpp"

using namespace ilcan;

TEST(StudyImuDelay, ThePresetsConfiguredDelayUnlessGiven) {
  study::ExperimentOptions o;
  o.realism = sim::Realism::kReal;
  EXPECT_NEAR(study::imu_delay_of(o), 3.5 / 819.2 + 0.5e-3, 1e-15);
  o.realism_off = {"imu-filter"};
  EXPECT_NEAR(study::imu_delay_of(o), 0.5 / 819.2 + 0.5e-3, 1e-15);
  o.realism_off.clear();
  o.imu_delay_s = 0.0;
  EXPECT_EQ(study::imu_delay_of(o), 0.0);
  o.imu_delay_s.reset();
  o.realism = sim::Realism::kIdeal;
  EXPECT_EQ(study::imu_delay_of(o), 0.0);
  o.realism = sim::Realism::kPaper;
  EXPECT_EQ(study::imu_delay_of(o), 0.0);
}
