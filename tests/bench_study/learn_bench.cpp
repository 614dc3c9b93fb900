// Cost of one learn step of `ilcan learn` on a 10 s, 6-joint, 1 kHz run (issue 7: ≤ 0.5 s on one
// core, estimation included): decode the candump trace, estimate the load side (eq. 35–43, EM
// included), errors, updates (29–31) and the next tables through F1/F2 (7–8) — everything
// `ilcan learn` does except reading the files it is given and writing the result.
// The run: 22 turns of the 4 cm circle of config/trajectories/circle.yaml (≈ 10 s of motion),
// the real controller in lockstep with the virtual robot (seed 1, mismatch 1), made once before
// the timing.
//   ilcan_learn_bench [--benchmark_filter=...]
#include <benchmark/benchmark.h>

#include <cstdio>
#include <filesystem>
#include <numbers>
#include <string>

#include "ilcan/config/robot_config.hpp"
#include "ilcan/config/trajectory_config.hpp"
#include "ilcan/ilc/feedforward.hpp"
#include "ilcan/ilc/learn.hpp"
#include "ilcan/ilc/learn_state.hpp"
#include "ilcan/model/robot_model.hpp"
#include "ilcan/model/trajectory.hpp"
#include "ilcan/study/experiment.hpp"
#include "ilcan/study/lockstep.hpp"
#include "ilcan/study/run_analysis.hpp"

namespace {

using namespace ilcan;  // NOLINT(google-build-using-namespace)
namespace fs = std::filesystem;

struct Run {
  config::RobotConfig cfg;
  model::RobotModel robot;
  model::JointTrajectory traj;
  control::Tables tables;
  std::string trace;

  Run()
      : cfg(config::load_robot_config(std::string(ILCAN_SOURCE_DIR) + "/config/default.yaml")),
        robot(model::RobotModel::from_config(cfg)),
        traj(make_traj(cfg, robot)),
        tables(ilc::initial_tables(cfg, robot, traj)) {
    const fs::path dir = fs::temp_directory_path() / "ilcan_learn_bench";
    fs::create_directories(dir);
    trace = (dir / "trace.log").string();
    study::LockstepOptions lo;
    lo.physics.seed = 1;
    lo.physics.initial_q_l = traj.derivative[0].col(0);
    lo.trace_path = trace;
    const study::LockstepResult r = study::run_lockstep(cfg, tables, lo);
    if (!r.completed) throw std::runtime_error("learn bench: the lockstep run stopped: " + r.stop_text);
  }

  static model::JointTrajectory make_traj(const config::RobotConfig& cfg,
                                          const model::RobotModel& robot) {
    config::TrajectorySpec spec = config::default_square();
    spec.name = "circle-10s";
    config::CirclePath c;
    c.centre_m = {0.89, 0.0, 1.295};
    c.radius_m = 0.04;
    c.plane = config::Plane::kYZ;
    c.start_angle_rad = -std::numbers::pi / 2;
    c.sweep_rad = 22 * 2 * std::numbers::pi;
    spec.path = c;
    return model::make_trajectory(robot, spec, static_cast<double>(cfg.control_period_us) * 1e-6);
  }
};

const Run& run() {
  static const Run r;
  return r;
}

void BM_LearnStep10s(benchmark::State& state) {
  const Run& r = run();
  const ilc::Setting setting = ilc::Setting::kHybridLoad;
  ilc::LearnOptions lo;  // `ilcan learn`'s defaults
  for (auto _ : state) {
    const study::RunAnalysis ra = study::analyse_run(r.cfg, r.robot, r.traj, r.tables, r.trace, "");
    ilc::LearnResult res = ilc::learn_step(r.cfg, r.robot, r.traj, r.tables,
                                           ilc::initial_learn_state(setting), setting, ra.measured, lo);
    benchmark::DoNotOptimize(res.tables.header.samples);
  }
  state.counters["samples"] = static_cast<double>(r.traj.samples());
}
BENCHMARK(BM_LearnStep10s)->Unit(benchmark::kMillisecond)->MinTime(2.0);

void BM_LearnOnly10s(benchmark::State& state) {
  const Run& r = run();
  const ilc::Setting setting = ilc::Setting::kHybridLoad;
  const study::RunAnalysis ra = study::analyse_run(r.cfg, r.robot, r.traj, r.tables, r.trace, "");
  ilc::LearnOptions lo;
  for (auto _ : state) {
    ilc::LearnResult res = ilc::learn_step(r.cfg, r.robot, r.traj, r.tables,
                                           ilc::initial_learn_state(setting), setting, ra.measured, lo);
    benchmark::DoNotOptimize(res.tables.header.samples);
  }
}
BENCHMARK(BM_LearnOnly10s)->Unit(benchmark::kMillisecond)->MinTime(2.0);

}  // namespace

BENCHMARK_MAIN();
