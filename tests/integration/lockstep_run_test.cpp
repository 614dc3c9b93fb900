// The real controller against the virtual robot, in lockstep: boot, enable, settle, play a
// table, hold, shut down — and every stop cause ends with the drives disabled.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <numbers>
#include <string>

#include "ilcan/config/robot_config.hpp"
#include "ilcan/control/tables.hpp"
#include "ilcan/drivers/candump_log.hpp"
#include "ilcan/model/dynamics.hpp"
#include "ilcan/model/kinematics.hpp"
#include "ilcan/model/robot_model.hpp"
#include "ilcan/sim/sensors.hpp"
#include "ilcan/study/lockstep.hpp"

using namespace ilcan;

namespace {

config::RobotConfig default_config() {
  return config::load_robot_config(std::string(ILCAN_SOURCE_DIR) + "/config/default.yaml");
}

// A gravity-compensated joint move: q_l(t) = q0 + a·(1 − cos(π t/T_m))/2 on every joint over
// T_m, then rest. Motor reference N (q_l + K⁻¹ G(q_l)), feedforward G(q_l)/N (no dynamics: the
// PID does the rest).
control::Tables joint_move(const config::RobotConfig& cfg, double amplitude_rad, double move_s,
                           std::size_t samples) {
  control::TablesHeader h;
  h.robot = cfg.robot;
  h.trajectory = "joint-move";
  h.sample_period_s = static_cast<double>(cfg.control_period_us) * 1e-6;
  h.joints = cfg.joints.size();
  h.samples = samples;
  control::Tables t = control::Tables::zeros(h);
  const model::RobotModel m = model::RobotModel::from_config(cfg);
  model::ModelWorkspace ws(m);
  const model::JointVector q0 = sim::home_posture();
  for (std::size_t j = 0; j < samples; ++j) {
    const double ts = std::min(static_cast<double>(j) * h.sample_period_s, move_s);
    const double s = 0.5 * (1.0 - std::cos(std::numbers::pi * ts / move_s));
    const model::JointVector q = q0 + model::JointVector::Constant(amplitude_rad * s);
    const model::JointVector G = model::gravity_torque(m, ws, q);
    for (std::size_t i = 0; i < h.joints; ++i) {
      const auto& jc = cfg.joints[i];
      const int ii = static_cast<int>(i);
      t.reference_rad[t.at(j, i)] = jc.gear_ratio * (q(ii) + G(ii) / jc.elastic.stiffness);
      t.feedforward_Nm[t.at(j, i)] = G(ii) / jc.gear_ratio;
    }
  }
  return t;
}

}  // namespace

TEST(LockstepRun, PidPlaysAJointMoveFollowsItAndShutsDownCleanly) {
  const auto cfg = default_config();
  const control::Tables tables = joint_move(cfg, 0.1, 0.8, 1500);
  study::LockstepOptions o;
  o.physics.seed = 3;
  o.physics.initial_q_l = sim::home_posture();
  const std::string dir = std::string(ILCAN_BINARY_DIR) + "/lockstep-run";
  std::filesystem::create_directories(dir);
  o.trace_path = dir + "/trace.log";
  o.tracker_path = dir + "/tracker.csv";
  const study::LockstepResult r = study::run_lockstep(cfg, tables, o);
  ASSERT_TRUE(r.completed) << r.stop_text;
  EXPECT_EQ(r.trace_dropped, 0U);
  EXPECT_GT(r.trace_frames, 1500U * 20U);
  EXPECT_GT(r.play_start_cycle, 0);

  // The tracker saw the TCP move and come to rest where the final posture puts it.
  const auto track = sim::read_tracker_csv(o.tracker_path);
  ASSERT_GT(track.size(), 1500U);
  const model::RobotModel m = model::RobotModel::from_config(cfg);
  model::ModelWorkspace ws(m);
  const model::Vector3d p_end =
      model::pose_WE(m, ws, sim::home_posture() + model::JointVector::Constant(0.1)).translation();
  const model::Vector3d p_start = model::pose_WE(m, ws, sim::home_posture()).translation();
  EXPECT_LT((track.front().p_WE - p_start).norm(), 2e-3);
  // The last rows are after the shutdown: the arm hangs on its brakes near the final pose.
  EXPECT_LT((track.back().p_WE - p_end).norm(), 5e-3)
      << "end " << track.back().p_WE.transpose() << " expected " << p_end.transpose();
  EXPECT_GT((p_end - p_start).norm(), 0.05);

  // The trace is a candump log that decodes completely.
  const auto log = drivers::read_candump_file(o.trace_path);
  EXPECT_EQ(log.entries.size(), r.trace_frames);
}

TEST(LockstepRun, SameSeedGivesTheSameTraceBitForBit) {
  const auto cfg = default_config();
  const control::Tables tables = joint_move(cfg, 0.05, 0.3, 400);
  const std::string dir = std::string(ILCAN_BINARY_DIR) + "/lockstep-run";
  std::filesystem::create_directories(dir);
  std::string text[2];
  for (int k = 0; k < 2; ++k) {
    study::LockstepOptions o;
    o.physics.seed = 11;
    o.trace_path = dir + "/repeat" + std::to_string(k) + ".log";
    o.tracker_path = dir + "/repeat" + std::to_string(k) + ".csv";
    const auto r = study::run_lockstep(cfg, tables, o);
    ASSERT_TRUE(r.completed) << r.stop_text;
    std::ifstream a(o.trace_path), b(o.tracker_path);
    text[k] = std::string(std::istreambuf_iterator<char>(a), {}) +
              std::string(std::istreambuf_iterator<char>(b), {});
  }
  EXPECT_EQ(text[0], text[1]);
}
