// The virtual robot started at a tables file's first posture (`ilcan sim --start-from`,
// PhysicsOptions::initial_q_m): the motors stand at the first motor-side reference q̄_md(0),
// where ilcan-rt checks them before it enables, and the robot is at rest there.
#include <gtest/gtest.h>

#include <stdexcept>
#include <string>

#include "ilcan/config/robot_config.hpp"
#include "ilcan/config/trajectory_config.hpp"
#include "ilcan/control/tables.hpp"
#include "ilcan/ilc/feedforward.hpp"
#include "ilcan/model/robot_model.hpp"
#include "ilcan/model/trajectory.hpp"
#include "ilcan/sim/robot_physics.hpp"

namespace ilcan {
namespace {

config::RobotConfig default_config() {
  return config::load_robot_config(std::string(ILCAN_SOURCE_DIR) + "/config/default.yaml");
}

//! The iteration-0 tables of a trajectory (what `ilcan tables init` writes).
control::Tables tables_of(const config::RobotConfig& cfg, const config::TrajectorySpec& spec) {
  const model::RobotModel robot = model::RobotModel::from_config(cfg);
  const double T = static_cast<double>(cfg.control_period_us) * 1e-6;
  return ilc::initial_tables(cfg, robot, model::make_trajectory(robot, spec, T));
}

sim::JointVector first_reference(const control::Tables& t) {
  sim::JointVector q;
  for (int j = 0; j < sim::kJoints; ++j) q(j) = t.reference_rad[t.at(0, static_cast<std::size_t>(j))];
  return q;
}

// Square (the README's hand flow) and pick-and-place (another start posture), over true robots
// of several seeds and mismatch scales: the start's motor angles are the reference to 1e-6 rad
// (the solve reaches 1e-10), and so are the drives' motor positions.
TEST(StartFromTables, MotorAnglesEqualTheFirstReference) {
  const config::RobotConfig cfg = default_config();
  for (const char* file : {"square.yaml", "pick_place.yaml"}) {
    const control::Tables t = tables_of(
        cfg, config::load_trajectory(std::string(ILCAN_SOURCE_DIR) + "/config/trajectories/" + file));
    const sim::JointVector q_ref = first_reference(t);
    for (std::uint64_t seed : {1U, 2U, 3U, 7U}) {
      for (double mismatch : {0.0, 1.0, 1.5}) {
        sim::PhysicsOptions po;
        po.seed = seed;
        po.mismatch_scale = mismatch;
        po.initial_q_m = q_ref;
        sim::RobotPhysics physics(cfg, po);
        for (int j = 0; j < sim::kJoints; ++j) {
          SCOPED_TRACE(std::string(file) + " seed " + std::to_string(seed) + " mismatch " +
                       std::to_string(mismatch) + " joint " + std::to_string(j + 1));
          EXPECT_NEAR(physics.plant().state().q_m(j), q_ref(j), 1e-6);
          EXPECT_NEAR(physics.motor(static_cast<std::size_t>(j))->position_rad(), q_ref(j), 1e-6);
          EXPECT_EQ(physics.plant().state().qd_m(j), 0.0);
          EXPECT_EQ(physics.plant().state().qd_l(j), 0.0);
        }
      }
    }
  }
}

// The defect this guards against: the load posture q_l = q̄_md(0) / N (what the lockstep
// passes) puts the motors N K⁻¹ G(q_l) away from the reference — far more than any start
// tolerance — so the solve is needed; and its posture is such a rest: with the brakes released
// and the hold torque G/N applied, nothing moves.
TEST(StartFromTables, TheStartIsAStaticEquilibriumAndTheNaivePostureIsNot) {
  const config::RobotConfig cfg = default_config();
  const control::Tables t = tables_of(cfg, config::default_square());
  const sim::JointVector q_ref = first_reference(t);

  sim::PhysicsOptions naive;
  naive.seed = 1;
  sim::JointVector q_l = q_ref;
  for (int j = 0; j < sim::kJoints; ++j) q_l(j) /= cfg.joints[static_cast<std::size_t>(j)].gear_ratio;
  naive.initial_q_l = q_l;
  sim::RobotPhysics naive_physics(cfg, naive);
  EXPECT_GT((naive_physics.plant().state().q_m - q_ref).cwiseAbs().maxCoeff(), 1e-3)
      << "gravity winds the springs up: the naive posture's motors are off the reference";

  sim::PhysicsOptions po;
  po.seed = 1;
  po.initial_q_m = q_ref;
  sim::RobotPhysics physics(cfg, po);
  sim::ElasticPlant& plant = physics.plant();
  const sim::JointVector hold = plant.drive_torque();
  for (std::size_t j = 0; j < static_cast<std::size_t>(sim::kJoints); ++j) plant.set_brake(j, false);
  plant.set_drive_torques(hold);
  for (int k = 0; k < 500; ++k) plant.step(1e-3);  // 0.5 s free, motors on the hold torque
  for (int j = 0; j < sim::kJoints; ++j) {
    SCOPED_TRACE("joint " + std::to_string(j + 1));
    EXPECT_NEAR(plant.state().q_m(j), q_ref(j), 1e-6);
    EXPECT_NEAR(plant.state().qd_m(j), 0.0, 1e-5);
    EXPECT_NEAR(plant.state().qd_l(j), 0.0, 1e-5);
  }
}

TEST(StartFromTables, BothStartsOrAnUnreachablePostureAreRefused) {
  const config::RobotConfig cfg = default_config();
  sim::PhysicsOptions po;
  po.initial_q_l = sim::home_posture();
  po.initial_q_m = sim::JointVector::Zero();
  EXPECT_THROW(sim::RobotPhysics(cfg, po), std::invalid_argument);

  // No iteration at all: a motor angle away from the plain q_m/N start is not reached.
  sim::RobotPhysics physics(cfg, sim::PhysicsOptions{});
  sim::JointVector q_m = physics.plant().state().q_m;
  try {
    (void)sim::set_equilibrium_at_motor(physics.plant(), q_m, 1e-10, 0);
    FAIL() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("after 0 iterations"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace ilcan
