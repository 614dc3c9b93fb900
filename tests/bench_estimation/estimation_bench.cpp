// Cost of the load-side estimator on a 10 s, 6-joint, 1 kHz run of the shipped robot: the KKF +
// RTS smoother + EM of all joints (eq. 42–43) alone, one E-step alone, and the whole pipeline
// (eq. 35–43 plus the TCP forward kinematics). Synthetic motion: seeded sinusoids, ideal
// specific force plus 9 mg noise, q_m and τ_m from eq. (3a). EM iterations are reported as a
// counter.
//   ilcan_estimation_bench [--benchmark_filter=...]
#include <benchmark/benchmark.h>

#include <cmath>
#include <numbers>
#include <random>
#include <string>

#include "ilcan/config/robot_config.hpp"
#include "ilcan/estimation/load_estimator.hpp"
#include "ilcan/model/kinematics.hpp"

namespace {

using namespace ilcan;  // NOLINT(google-build-using-namespace)

struct Setup {
  config::RobotConfig cfg;
  model::RobotModel model;
  std::array<model::ElasticJoint, model::kJoints> joints;
  estimation::EstimatorInput input;

  Setup()
      : cfg(config::load_robot_config(std::string(ILCAN_SOURCE_DIR) + "/config/default.yaml")),
        model(model::RobotModel::from_config(cfg)),
        joints(model::elastic_joints(cfg)) {
    model::ModelWorkspace ws(model);
    std::mt19937_64 g(7);
    std::normal_distribution<double> n(0, 1);
    const double dt = 1e-3;
    const Eigen::Index M = 10000;
    input.period_s = dt;
    input.q_m.resize(model::kJoints, M);
    input.tau_m.resize(model::kJoints, M);
    input.qdd_md.resize(model::kJoints, M);
    input.f_S.resize(3, M);
    model::JointVector q0;
    q0 << 0, 0.3, 0.2, 0, -1.3, 0;
    for (Eigen::Index j = 0; j < M; ++j) {
      const double t = static_cast<double>(j) * dt;
      model::JointVector q, qd, qdd;
      for (int i = 0; i < model::kJoints; ++i) {
        const double w = 2 * std::numbers::pi * (0.5 + 0.4 * i);
        const double a = 0.1;
        q(i) = q0(i) + a * std::sin(w * t);
        qd(i) = a * w * std::cos(w * t);
        qdd(i) = -a * w * w * std::sin(w * t);
        const model::ElasticJoint& p = joints[static_cast<std::size_t>(i)];
        const double delta = p.load_inertia * qdd(i) / p.stiffness;
        input.q_m(i, j) = p.gear_ratio * (q(i) + delta);
        input.qdd_md(i, j) = p.gear_ratio * qdd(i);
        input.tau_m(i, j) = p.motor_inertia * input.qdd_md(i, j) +
                            p.stiffness * delta / p.gear_ratio +
                            1e-3 * p.stiffness / p.gear_ratio * n(g);
      }
      input.f_S.col(j) =
          model::specific_force_S(model, ws, q, qd, qdd) + 0.088 * model::Vector3d(n(g), n(g), n(g));
    }
  }
};

Setup& setup() {
  static Setup s;
  return s;
}

void BM_EstimateLoadStates10s(benchmark::State& state) {
  Setup& s = setup();
  double iterations = 0;
  for (auto _ : state) {
    const estimation::EstimatorResult r = estimation::estimate_load_states(s.model, s.joints, s.input);
    iterations = 0;
    for (const auto& f : r.fit) iterations += f.em_iterations;
    benchmark::DoNotOptimize(r.q_l.data());
  }
  state.counters["em_iterations_per_joint"] = iterations / model::kJoints;
}
BENCHMARK(BM_EstimateLoadStates10s)->Unit(benchmark::kMillisecond);

// KKF + EM of 6 joints on the rough estimate and IDK accelerations of the run.
void BM_KkfEm6Joints10s(benchmark::State& state) {
  Setup& s = setup();
  model::ModelWorkspace ws(s.model);
  const auto rough = estimation::rough_load_estimate(s.joints, 1e-3, s.input.q_m, s.input.tau_m,
                                                     s.input.qdd_md);
  const auto idk = estimation::inverse_differential_kinematics(s.model, ws, 1e-3, rough.q_l,
                                                               rough.qd_l, s.input.f_S);
  const estimation::KalmanModel m = estimation::kinematic_model(1e-3);
  std::array<Eigen::VectorXd, model::kJoints> y, u;
  for (int i = 0; i < model::kJoints; ++i) {
    y[static_cast<std::size_t>(i)] = rough.q_l.row(i).transpose();
    u[static_cast<std::size_t>(i)] = idk.qdd_l.row(i).transpose();
  }
  estimation::KalmanParams p0;
  p0.R = 1e-6;
  p0.Q = Eigen::Vector2d(1e-12, 1e-6).asDiagonal();
  p0.P1 = Eigen::Vector2d(1e-4, 1e-2).asDiagonal();
  double iterations = 0;
  for (auto _ : state) {
    iterations = 0;
    for (std::size_t i = 0; i < model::kJoints; ++i) {
      const auto fit = estimation::fit_em(m, p0, y[i].data(), u[i].data(),
                                          static_cast<std::size_t>(y[i].size()));
      iterations += fit.iterations;
      benchmark::DoNotOptimize(fit.params.R);
    }
  }
  state.counters["em_iterations_per_joint"] = iterations / model::kJoints;
}
BENCHMARK(BM_KkfEm6Joints10s)->Unit(benchmark::kMillisecond);

// One E-step (filter + smoother) of one joint, 10 000 samples.
void BM_KalmanSmooth1Joint10s(benchmark::State& state) {
  const std::size_t T = 10000;
  std::vector<double> y(T), u(T);
  std::mt19937_64 g(3);
  std::normal_distribution<double> n(0, 1);
  for (std::size_t t = 0; t < T; ++t) {
    y[t] = std::sin(0.001 * static_cast<double>(t)) + 1e-3 * n(g);
    u[t] = -std::sin(0.001 * static_cast<double>(t));
  }
  const estimation::KalmanModel m = estimation::kinematic_model(1e-3);
  estimation::KalmanParams p;
  p.R = 1e-6;
  p.Q = Eigen::Vector2d(1e-12, 1e-6).asDiagonal();
  estimation::SmootherOutput out;
  for (auto _ : state) {
    estimation::kalman_smooth(m, p, y.data(), u.data(), T, out);
    benchmark::DoNotOptimize(out.log_likelihood);
  }
}
BENCHMARK(BM_KalmanSmooth1Joint10s)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
