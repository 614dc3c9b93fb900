// Identification on the virtual robot: run 0 of the study (the square on the initial tables) in
// lockstep, its trace identified, the result compared with the simulator's true parameters
// (which the identification never sees): the payload mass within its confidence and a few kg,
// its centre of mass near E's origin (the simulator's payload is a point mass there), and the
// wrist's motor inertias, which the run excites, within their confidence.
#include "ilcan/identification/identify.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <iostream>
#include <string>
#include <unistd.h>

#include "ilcan/config/robot_config.hpp"
#include "ilcan/estimation/trace_samples.hpp"
#include "ilcan/ilc/feedforward.hpp"
#include "ilcan/model/trajectory.hpp"
#include "ilcan/sim/plant.hpp"
#include "ilcan/study/lockstep.hpp"
#include "test_options.hpp"

namespace ilcan::identification {
namespace {

const config::RobotConfig& cfg() {
  static const config::RobotConfig c =
      config::load_robot_config(std::string(ILCAN_SOURCE_DIR) + "/config/default.yaml");
  return c;
}

struct Case {
  Identification id;
  sim::PlantParams truth;
};

Case identify_seed(std::uint64_t seed) {
  const model::RobotModel robot = model::RobotModel::from_config(cfg());
  const model::JointTrajectory traj = model::make_trajectory(
      robot, config::default_square(), static_cast<double>(cfg().control_period_us) * 1e-6);
  const control::Tables tables = ilc::initial_tables(cfg(), robot, traj);
  const std::filesystem::path dir = std::filesystem::temp_directory_path() /
                                    ("ilcan_identify_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  study::LockstepOptions lo;
  lo.physics.seed = seed;
  lo.physics.mismatch_scale = 1.0;
  lo.physics.noise_seed = seed;
  lo.physics.initial_q_l = traj.derivative[0].col(0);
  lo.trace_path = (dir / ("trace_" + std::to_string(seed) + ".log")).string();
  const study::LockstepResult r = study::run_lockstep(cfg(), tables, lo);
  EXPECT_TRUE(r.completed) << r.stop_text;
  const estimation::TraceSamples s = estimation::read_trace(cfg(), lo.trace_path);
  Case c{identify(cfg(), robot, s), sim::true_params(cfg(), seed, 1.0)};
  std::filesystem::remove_all(dir);
  return c;
}

TEST(Identify, FindsThePayloadOfTheVirtualRobot) {
  for (std::uint64_t seed : {1u, 2u, 3u}) {
    const Case c = identify_seed(seed);
    const Identification& id = c.id;
    std::cout << "seed " << seed << ": payload " << id.tool_mass_kg << " +- "
              << 1.96 * id.tool[0].sigma << " kg (true " << c.truth.payload_kg << "), com "
              << id.tool_com_m.transpose() << " m\n";
    for (int i = 0; i < model::kJoints; ++i) {
      const auto& j = id.joints[static_cast<std::size_t>(i)];
      std::cout << "  joint " << i + 1 << ": M_m " << j.motor_inertia.value << " +- "
                << 1.96 * j.motor_inertia.sigma << " (true " << c.truth.motor_inertia(i)
                << ", nominal " << j.motor_inertia.nominal << ")\n";
    }
    EXPECT_NEAR(id.tool_mass_kg, c.truth.payload_kg, 2.0) << "seed " << seed;
    EXPECT_LT(id.tool_com_m.norm(), 0.05) << "seed " << seed;
    for (int i : {4, 5}) {
      const auto& j = id.joints[static_cast<std::size_t>(i)];
      EXPECT_NEAR(j.motor_inertia.value, c.truth.motor_inertia(i),
                  std::max(3.0 * j.motor_inertia.sigma, 0.05 * c.truth.motor_inertia(i)))
          << "seed " << seed << " joint " << i + 1;
    }
  }
}

TEST(Identify, RefusesATraceWithoutAnEnabledStretch) {
  const model::RobotModel robot = model::RobotModel::from_config(cfg());
  estimation::TraceSamples s;
  s.period_s = 1e-3;
  try {
    (void)identify(cfg(), robot, s);
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("operation enabled"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace ilcan::identification
