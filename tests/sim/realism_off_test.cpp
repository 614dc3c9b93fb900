// `--realism-off` / `--realism-only` (realism.hpp, switch_off): each name switches exactly its
// effect off, `real` with every effect off is `ideal`, an unknown name is refused with the list.
#include <gtest/gtest.h>

#include <stdexcept>
#include <string>
#include <vector>

#include "ilcan/config/robot_config.hpp"
#include "ilcan/model/kinematics.hpp"
#include "ilcan/model/robot_model.hpp"
#include "ilcan/sim/plant.hpp"
#include "ilcan/sim/realism.hpp"
#include "ilcan/sim/robot_physics.hpp"
#include "ilcan/sim/sensors.hpp"

namespace ilcan::sim {
namespace {

const config::RobotConfig& cfg() {
  static const config::RobotConfig c =
      config::load_robot_config(std::string(ILCAN_SOURCE_DIR) + "/config/default.yaml");
  return c;
}

std::vector<std::string> all_names() {
  std::vector<std::string> v;
  for (const std::string_view n : realism_effects()) v.emplace_back(n);
  return v;
}

TEST(RealismOff, EachNameSwitchesItsOwnEffectOnly) {
  const RealismOptions real = realism_preset(Realism::kReal);
  {
    const RealismOptions o = realism_preset(Realism::kReal, {"kinematics"});
    EXPECT_EQ(o.kinematic_error_m, 0.0);
    EXPECT_EQ(o.imu.average_taps, real.imu.average_taps);
    EXPECT_EQ(o.transmission.backlash_arcmin, real.transmission.backlash_arcmin);
  }
  {
    const RealismOptions o = realism_preset(Realism::kReal, {"imu-filter"});
    EXPECT_EQ(o.imu.average_taps, 1);
    EXPECT_EQ(o.imu.latency_s, real.imu.latency_s);
    EXPECT_TRUE(o.imu.pipeline);
    EXPECT_EQ(o.kinematic_error_m, real.kinematic_error_m);
  }
  {
    const RealismOptions o = realism_preset(Realism::kReal, {"imu-latency", "backlash"});
    EXPECT_EQ(o.imu.latency_s, 0.0);
    EXPECT_EQ(o.imu.average_taps, real.imu.average_taps);
    EXPECT_EQ(o.transmission.backlash_arcmin, 0.0);
    EXPECT_EQ(o.transmission.hardening, real.transmission.hardening);
  }
  {
    const RealismOptions o = realism_preset(Realism::kPaper, {"payload"});
    EXPECT_EQ(o.tool.unknown_payload_kg, 0.0);
    EXPECT_GT(realism_preset(Realism::kPaper).tool.unknown_payload_kg, 0.0);
  }
  // Nothing off: the preset.
  const RealismOptions same = realism_preset(Realism::kReal, {});
  EXPECT_EQ(same.kinematic_error_m, real.kinematic_error_m);
  EXPECT_EQ(same.imu.mounting_rad, real.imu.mounting_rad);
}

TEST(RealismOff, RealWithEveryEffectOffIsIdeal) {
  const RealismOptions o = realism_preset(Realism::kReal, all_names());
  EXPECT_FALSE(o.imu.pipeline);
  EXPECT_TRUE(o.ideal_imu_noise);
  EXPECT_EQ(o.kinematic_error_m, 0.0);
  EXPECT_EQ(o.tool.mass_tolerance, 0.0);
  EXPECT_EQ(o.tool.com_tolerance_m, 0.0);
  EXPECT_EQ(o.tool.unknown_payload_kg, 0.0);
  for (std::uint64_t seed : {1ULL, 5ULL}) {
    const PlantParams p = true_params(cfg(), seed, 1.0, o);
    const PlantParams i = true_params(cfg(), seed, 1.0, realism_preset(Realism::kIdeal));
    EXPECT_FALSE(p.transmission.active);
    EXPECT_EQ(p.stiffness, i.stiffness);
    EXPECT_EQ(p.motor_inertia, i.motor_inertia);
    EXPECT_EQ(p.payload_kg, i.payload_kg);
    const model::RobotModel a = true_model(cfg(), seed, 1.0, o);
    const model::RobotModel b = true_model(cfg(), seed, 1.0, realism_preset(Realism::kIdeal));
    model::ModelWorkspace wa(a), wb(b);
    const JointVector q = home_posture();
    EXPECT_EQ(model::pose_WE(a, wa, q).translation(), model::pose_WE(b, wb, q).translation());
  }
  // One effect kept is `ideal` plus that effect.
  const RealismOptions only = realism_preset(Realism::kReal, all_effects_but({"imu-filter"}));
  EXPECT_TRUE(only.imu.pipeline);
  EXPECT_EQ(only.imu.average_taps, 4);
  EXPECT_EQ(only.imu.latency_s, 0.0);
  EXPECT_TRUE(only.ideal_imu_noise);
  EXPECT_FALSE(true_params(cfg(), 1, 1.0, only).transmission.active);
}

TEST(RealismOff, AnUnknownNameIsRefusedWithTheValidOnes) {
  RealismOptions o = realism_preset(Realism::kReal);
  try {
    switch_off(o, {"kinematics", "imu-fir"});
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    const std::string w = e.what();
    EXPECT_NE(w.find("'imu-fir'"), std::string::npos) << w;
    for (const std::string& n : all_names()) EXPECT_NE(w.find(n), std::string::npos) << n;
  }
  EXPECT_EQ(o.kinematic_error_m, realism_preset(Realism::kReal).kinematic_error_m)
      << "a refused list changes nothing";
  EXPECT_THROW((void)all_effects_but({"backlsh"}), std::invalid_argument);
}

// The delay the estimator is given (imu_configured_delay_s) is the chain's: a ramp through the
// quiet `real` chain read at 1 kHz lags by it on average (FIR group delay 3/819.2 s, the read's
// mean age 0.5/819.2 s, 0.5 ms transport: 4.77 ms); no chain, no delay.
TEST(RealismOff, ConfiguredImuDelayIsTheChainsDelay) {
  ImuRealism r = realism_preset(Realism::kReal).imu;
  EXPECT_NEAR(imu_configured_delay_s(r), 3.5 / 819.2 + 0.5e-3, 1e-15);
  r.accel_density = r.gyro_density = 0;
  r.accel_bias_instability = r.gyro_bias_instability = 0;
  r.accel_scale_error = r.gyro_scale_error = 0;
  r.accel_cross_axis_rad = r.gyro_cross_axis_rad = r.mounting_rad = 0;
  ImuPipeline pipe(r, ImuNoise::none(), 1);
  const double a = 2.0;  // m/s² per s
  double lag = 0;
  int n = 0;
  for (int k = 0; k < 20000; ++k) {
    const double t = k * 1e-3;
    Vec3 fo{}, wo{};
    pipe.push(t, {a * t, 0, 0}, {0, 0, 0}, fo, wo);
    if (k < 100) continue;
    lag += t - fo[0] / a;
    ++n;
  }
  EXPECT_NEAR(lag / n, imu_configured_delay_s(r), 0.02e-3);
  EXPECT_EQ(imu_configured_delay_s(realism_preset(Realism::kIdeal).imu), 0.0);
  EXPECT_EQ(imu_configured_delay_s(realism_preset(Realism::kPaper).imu), 0.0);
  EXPECT_EQ(imu_configured_delay_s(realism_preset(Realism::kReal, all_names()).imu), 0.0);
  EXPECT_NEAR(imu_configured_delay_s(realism_preset(Realism::kReal, {"imu-filter"}).imu),
              0.5 / 819.2 + 0.5e-3, 1e-15);
}

}  // namespace
}  // namespace ilcan::sim
