// The load-side estimator (eq. 35–43) on a real lockstep run of the paper's square: the rough
// estimate q̂_l^o and the fused KKF-EM estimate against the TRUE load angles of the virtual
// robot, sample-aligned (trace sample i ↔ plant state at SYNC i), and the TCP against the
// ground-truth tracker.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "ilcan/config/robot_config.hpp"
#include "ilcan/config/trajectory_config.hpp"
#include "ilcan/drivers/sdo_runner.hpp"
#include "ilcan/ilc/feedforward.hpp"
#include "ilcan/model/kinematics.hpp"
#include "ilcan/model/robot_model.hpp"
#include "ilcan/model/trajectory.hpp"
#include "ilcan/rt/controller.hpp"
#include "ilcan/rt/device_boot.hpp"
#include "ilcan/rt/trace_recorder.hpp"
#include "ilcan/sim/device_rig.hpp"
#include "ilcan/sim/sensors.hpp"
#include "ilcan/study/run_analysis.hpp"

using namespace ilcan;

namespace {

struct TruthRun {
  std::int64_t play_start = -1;
  std::map<long, sim::PlantState> state;  //!< by SYNC index (plant time / T)
  model::JointVector stiffness = model::JointVector::Zero();  //!< true K_J [Nm/rad]
  model::Vector3d accel_bias_S = model::Vector3d::Zero();    //!< true IMU bias [m/s²]
  model::Vector3d gyro_bias_S = model::Vector3d::Zero();     //!< true gyro bias [rad/s]
};

// run_lockstep (study/src/lockstep.cpp) with the plant state recorded at every SYNC.
// Writes dir/trace.log and dir/tracker.csv.
TruthRun run_with_truth(const config::RobotConfig& cfg, const control::Tables& tables,
                        const sim::PhysicsOptions& physics, const std::string& dir) {
  std::filesystem::create_directories(dir);
  const std::string trace_path = dir + "/trace.log", tracker_path = dir + "/tracker.csv";
  const std::int64_t period_ns = static_cast<std::int64_t>(cfg.control_period_us) * 1000;
  const double T = static_cast<double>(period_ns) * 1e-9;
  rt::ControllerOptions co_opt;
  const std::uint64_t max_cycles =
      rt::max_run_cycles(co_opt, tables.header.samples, cfg.control_period_us);
  sim::RigOptions ro;
  ro.physics = physics;
  if (ro.physics->tracker.capacity == 0) ro.physics->tracker.capacity = max_cycles + 16;
  sim::DeviceRig rig(cfg, ro);
  std::vector<std::string> names;
  for (const auto& b : cfg.buses) names.push_back(b.interface);
  auto trace = std::make_unique<rt::TraceRecorder>(trace_path, names, 1U << 16,
                                                   rt::kLockstepEpochNs);
  namespace co = drivers::canopen;
  co::SdoRunner runner(
      rig.controller(), co::sim_clock(rig.network(), [&rig](std::int64_t) { rig.step_devices(); }),
      [&trace](const drivers::RxFrame& f) { (void)trace->record(f); });
  rt::boot_devices(runner, cfg);
  trace->drain();
  rt::Controller controller(cfg, tables, rig.controller(), {}, co_opt);
  controller.exchange().set_frame_observer(&rt::TraceRecorder::observer, trace.get());
  std::int64_t t = rig.network().now_ns();
  controller.activate(t);
  TruthRun out;
  sim::ElasticPlant& plant = rig.physics()->plant();
  out.stiffness = rig.physics()->true_params().stiffness;
  const sim::Vec3 ab = static_cast<sim::PlantImuSource*>(rig.physics()->imu_source())->accel_bias();
  out.accel_bias_S = model::Vector3d(ab[0], ab[1], ab[2]);
  const sim::Vec3 gb = static_cast<sim::PlantImuSource*>(rig.physics()->imu_source())->gyro_bias();
  out.gyro_bias_S = model::Vector3d(gb[0], gb[1], gb[2]);
  while (!controller.done() && controller.cycles() < max_cycles) {
    t += period_ns;
    rig.run_until(t);
    out.state[std::lround(plant.time_s() / T)] = plant.state();
    (void)controller.cycle(t);
    if ((controller.cycles() & 63) == 0) trace->drain();
  }
  rig.run_until(t + 5 * period_ns);
  trace->close();
  sim::write_tracker_csv(tracker_path, rig.physics()->tracker().samples());
  EXPECT_TRUE(controller.completed());
  out.play_start = controller.play_start_cycle();
  return out;
}

double rms(const Eigen::VectorXd& e) { return std::sqrt(e.squaredNorm() / static_cast<double>(e.size())); }

}  // namespace

TEST(EstimatorLockstep, FusedEstimateBeatsTheMotorOnlyEstimateOnTheSquare) {
  const auto cfg =
      config::load_robot_config(std::string(ILCAN_SOURCE_DIR) + "/config/default.yaml");
  const model::RobotModel robot = model::RobotModel::from_config(cfg);
  const double T = static_cast<double>(cfg.control_period_us) * 1e-6;
  const model::JointTrajectory traj = model::make_trajectory(robot, config::default_square(), T);
  const control::Tables tables = ilc::initial_tables(cfg, robot, traj);
  sim::PhysicsOptions po;
  po.seed = 1;
  po.noise_seed = 1000003;
  // Other robots / noise draws for a by-hand robustness check (the assertions are for seed 1).
  if (const char* e = std::getenv("ILCAN_EST_SEED")) po.seed = std::strtoull(e, nullptr, 10);
  if (const char* e = std::getenv("ILCAN_EST_NOISE_SEED"))
    po.noise_seed = std::strtoull(e, nullptr, 10);
  po.initial_q_l = traj.derivative[0].col(0);
  const std::string dir = std::string(ILCAN_BINARY_DIR) + "/estimator-lockstep";
  const TruthRun truth = run_with_truth(cfg, tables, po, dir);
  ASSERT_GT(truth.play_start, 0);

  study::AnalysisOptions ao;
  ao.play_start = static_cast<std::size_t>(truth.play_start);
  // The paper's accelerometer-only eq. (38)–(43) on the same run, for the before/after table.
  study::AnalysisOptions ao_paper = ao;
  ao_paper.estimator.idk.use_gyroscope = false;
  ao_paper.estimator.remove_input_bias = false;
  ao_paper.estimator.fit_compliance = false;
  ao_paper.estimator.fit_accel_bias = false;
  const study::RunAnalysis rp = study::analyse_run(cfg, robot, traj, tables, dir + "/trace.log",
                                                   dir + "/tracker.csv", ao_paper);
  const study::RunAnalysis ra =
      study::analyse_run(cfg, robot, traj, tables, dir + "/trace.log", dir + "/tracker.csv", ao);
  // The gyro-aided IDK (IdkOptions::use_gyroscope, off by default) with the same fits.
  study::AnalysisOptions ao_gyro = ao;
  ao_gyro.estimator.idk.use_gyroscope = true;
  // With the gyro-aided IDK, joint 6's θ comes out at −0.99 (true −0.05) and cuts its error
  // 5.08 → 0.96 mrad: the term stands in for something else there (the wrist's small, varying
  // deflection). The compliance limit (0.8) is for the default accelerometer-only IDK; here it
  // would hold θ_6 at 0 (4.52 mrad).
  ao_gyro.estimator.compliance_limit = 0;
  const study::RunAnalysis rg = study::analyse_run(cfg, robot, traj, tables, dir + "/trace.log",
                                                   dir + "/tracker.csv", ao_gyro);
  if (std::getenv("ILCAN_EST_VARIANTS")) {
    for (int v = 0; v < 16; ++v) {
      study::AnalysisOptions o = ao;
      o.estimator.idk.use_gyroscope = (v & 1) != 0;
      o.estimator.remove_input_bias = (v & 2) != 0;
      o.estimator.fit_compliance = (v & 4) != 0;
      o.estimator.fit_accel_bias = (v & 8) != 0;
      const study::RunAnalysis rv = study::analyse_run(cfg, robot, traj, tables,
                                                       dir + "/trace.log", dir + "/tracker.csv", o);
      std::printf("variant gyro %d c %d theta %d beta %d: KKF-EM %.3f mm, ratio %.3f\n", v & 1,
                  (v >> 1) & 1, (v >> 2) & 1, (v >> 3) & 1, rv.errors.kkf_tcp_rms_mm,
                  rv.errors.kkf_tcp_rms_mm / rv.errors.motor_tcp_rms_mm);
    }
  }
  const auto& est = ra.estimate;
  const Eigen::Index M = est.samples();
  model::JointSeries q_true(model::kJoints, M), qd_true(model::kJoints, M);
  for (Eigen::Index j = 0; j < M; ++j) {
    const long i = static_cast<long>(ra.samples.first_sample) + j;
    ASSERT_TRUE(truth.state.count(i)) << i;
    q_true.col(j) = truth.state.at(i).q_l;
    qd_true.col(j) = truth.state.at(i).qd_l;
  }
  const auto joints = model::elastic_joints(cfg);
  std::printf("accelerometer bias fitted (%.4f, %.4f, %.4f), true (%.4f, %.4f, %.4f) m/s2\n",
              est.accel_bias_S(0), est.accel_bias_S(1), est.accel_bias_S(2),
              truth.accel_bias_S(0), truth.accel_bias_S(1), truth.accel_bias_S(2));
  std::printf("gyroscope bias fitted (%.5f, %.5f, %.5f), true (%.5f, %.5f, %.5f) rad/s\n",
              est.gyro_bias_S(0), est.gyro_bias_S(1), est.gyro_bias_S(2), truth.gyro_bias_S(0),
              truth.gyro_bias_S(1), truth.gyro_bias_S(2));
  for (int k = 0; k < model::kJoints; ++k) {
    // Compliance fit (load_estimator.hpp) against the true stiffness: θ = K̂_J/K_J − 1.
    const auto& f = est.fit[static_cast<std::size_t>(k)];
    const Eigen::VectorXd ey = (est.q_l_measurement.row(k) - q_true.row(k)).transpose();
    std::printf("joint %d: theta fitted %.4f true %.4f; KKF measurement err rms %.3g mrad "
                "(first %.3g); input bias %.3g rad/s2\n",
                k + 1, f.compliance_correction,
                joints[static_cast<std::size_t>(k)].stiffness / truth.stiffness(k) - 1.0,
                1e3 * rms(ey), 1e3 * ey(0), f.input_bias);
  }
  for (int k = 0; k < model::kJoints; ++k) {
    const Eigen::VectorXd er = (est.q_l_rough.row(k) - q_true.row(k)).transpose();
    const Eigen::VectorXd ef = (est.q_l.row(k) - q_true.row(k)).transpose();
    const Eigen::VectorXd ev = (est.qd_l_idk.row(k) - qd_true.row(k)).transpose();
    const Eigen::VectorXd evr = (est.qd_l_rough.row(k) - qd_true.row(k)).transpose();
    std::printf("joint %d: q rough rms %.3g mrad (first %.3g, mid %.3g), fused %.3g mrad (first %.3g); "
                "qd rough %.3g idk %.3g rad/s; sqrtR %.3g\n",
                k + 1, 1e3 * rms(er), 1e3 * er(0), 1e3 * er(M / 2), 1e3 * rms(ef), 1e3 * ef(0),
                rms(evr), rms(ev), std::sqrt(est.fit[static_cast<std::size_t>(k)].R));
  }
  if (std::getenv("ILCAN_EST_DUMP")) {
    std::FILE* f = std::fopen((dir + "/joints.csv").c_str(), "w");
    for (Eigen::Index j = 0; j < M; ++j) {
      for (int k = 0; k < model::kJoints; ++k)
        std::fprintf(f, "%s%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g", k ? "," : "", q_true(k, j),
                     est.q_l_rough(k, j), est.q_l(k, j), ra.samples.q_m(k, j), ra.samples.tau_cmd(k, j),
                     qd_true(k, j), est.qd_l_idk(k, j));
      std::fprintf(f, "\n");
    }
    std::fclose(f);
    f = std::fopen((dir + "/joints2.csv").c_str(), "w");
    for (Eigen::Index j = 0; j < M; ++j) {
      for (int k = 0; k < model::kJoints; ++k)
        std::fprintf(f, "%s%.9g,%.9g", k ? "," : "", est.q_l_measurement(k, j), est.qdd_l(k, j));
      std::fprintf(f, "\n");
    }
    std::fclose(f);
  }
  for (int sh = -2; sh <= 2; ++sh) {
    double sq = 0;
    for (int k = 0; k < model::kJoints; ++k)
      for (Eigen::Index j = 5; j + 5 < M; ++j) {
        const long i = static_cast<long>(ra.samples.first_sample) + j + sh;
        sq += std::pow(ra.samples.q_m(k, j) - truth.state.at(i).q_m(k), 2);
      }
    std::printf("q_m trace(i) vs truth(i%+d): rms %.4g rad\n", sh, std::sqrt(sq / (6.0 * static_cast<double>(M - 10))));
  }
  {
    model::ModelWorkspace ws(robot);
    model::JointSeries qdd_true = model::JointSeries::Zero(model::kJoints, M);
    for (Eigen::Index j = 1; j + 1 < M; ++j) qdd_true.col(j) = (qd_true.col(j + 1) - qd_true.col(j - 1)) / (2 * T);
    for (int sh = -2; sh <= 2; ++sh) {
      double sq = 0;
      int cnt = 0;
      for (Eigen::Index j = 5; j + 5 < M; ++j) {
        const model::Vector3d f = model::specific_force_S(robot, ws, q_true.col(j + sh), qd_true.col(j + sh), qdd_true.col(j + sh));
        sq += (ra.samples.f_S.col(j) - f).squaredNorm();
        ++cnt;
      }
      std::printf("f_S trace(i) vs ideal(truth i%+d): rms %.4g m/s2\n", sh, std::sqrt(sq / cnt));
    }
    // Paper (accelerometer only, no fits) / gyro-aided IDK / default, against the truth.
    for (int k = 0; k < model::kJoints; ++k) {
      const auto seg = [&](const model::JointSeries& x) {
        return Eigen::VectorXd((x.row(k) - qdd_true.row(k)).segment(5, M - 10).transpose());
      };
      const Eigen::VectorXd t0 = qdd_true.row(k).segment(5, M - 10).transpose();
      const double qdd_paper = rms(seg(rp.estimate.qdd_l));
      const double qdd_now = rms(seg(rg.estimate.qdd_l));
      const double q_gyro = rms((rg.estimate.q_l.row(k) - q_true.row(k)).transpose());
      const double q_paper =
          rms((rp.estimate.q_l.row(k) - q_true.row(k)).transpose());
      const double q_now = rms((est.q_l.row(k) - q_true.row(k)).transpose());
      const double q_rough = rms((est.q_l_rough.row(k) - q_true.row(k)).transpose());
      std::printf("joint %d: qdd err rms paper %.4g -> gyro %.4g rad/s2 (true qdd rms %.4g); "
                  "q err rms rough %.3g, KKF paper %.3g, gyro %.3g, default %.3g mrad\n",
                  k + 1, qdd_paper, qdd_now, rms(t0), 1e3 * q_rough, 1e3 * q_paper, 1e3 * q_gyro,
                  1e3 * q_now);
      // Measured: paper 37–2100, gyro 2.1–12.6 rad/s² (joints 4–6 carry the gyro's white
      // noise differenced over one period).
      EXPECT_LT(qdd_now, 20.0) << "joint " << k + 1 << ": IDK acceleration vs the truth";
      EXPECT_LT(qdd_now, 0.2 * qdd_paper) << "joint " << k + 1;
      // Fused position (default estimator) never much worse than the rough one: measured
      // 0.572/0.813, 0.110/0.358, 0.128/0.236, 3.98/4.38, 0.801/0.660, 2.98/3.06 mrad (issue
      // 19). Joint 5 is the exception: the smoothed Coulomb sign of eq. (35) took its rough
      // error 1.29 → 0.66 mrad, the fused one stayed 0.77–0.80 (with or without the motor
      // fit), 1.21×; before issue 19 1.21/1.15. The TCP still gains (0.261 → 0.211 mm).
      EXPECT_LT(q_now, (k == 4 ? 1.3 : 1.15) * q_rough) << "joint " << k + 1;
    }
    const auto q_err = [&](const model::JointSeries& x, int k) {
      return rms((x.row(k) - q_true.row(k)).transpose());
    };
    // The gyroscope's gain on the wrist joints (measured 4.43 → 1.40, 5.08 → 0.97 mrad).
    EXPECT_LT(q_err(rg.estimate.q_l, 3), 0.75 * q_err(est.q_l_rough, 3));
    EXPECT_LT(q_err(rg.estimate.q_l, 5), 0.5 * q_err(est.q_l_rough, 5));
  }
  // shift scan: rough estimate vs truth shifted by s samples
  for (int s = -3; s <= 3; ++s) {
    double sq = 0;
    for (int k = 0; k < model::kJoints; ++k)
      for (Eigen::Index j = 5; j + 5 < M; ++j) sq += std::pow(est.q_l_rough(k, j) - q_true(k, j + s), 2);
    std::printf("shift %d: rough rms %.4g mrad\n", s, 1e3 * std::sqrt(sq / (6.0 * static_cast<double>(M - 10))));
  }
  std::printf("TCP rms: tracker-ref %.3f mm, KKF-EM %.3f mm (paper's eq. 38-43 without the fits "
              "%.3f mm, gyro-aided IDK %.3f mm), motor-only %.3f mm; EM iterations",
              ra.errors.tcp_rms_mm, ra.errors.kkf_tcp_rms_mm, rp.errors.kkf_tcp_rms_mm,
              rg.errors.kkf_tcp_rms_mm, ra.errors.motor_tcp_rms_mm);
  for (const auto& f : est.fit) std::printf(" %d", f.em_iterations);
  std::printf("; estimator %.1f ms\n", 1e3 * est.total_s);
  // (Was 130–770 mrad on joints 4–6.) Before the fixes: motor-only 28.1 mm, KKF-EM 24.8 mm (wrist joints' q̂_l^o off by up to
  // 4 rad: τ_m's motor-loop chatter read as joint torque with q̈_md, and τ_cmd one period early).
  for (int k = 0; k < model::kJoints; ++k) {
    const Eigen::VectorXd er = (est.q_l_rough.row(k) - q_true.row(k)).transpose();
    EXPECT_LT(rms(er), 30e-3) << "joint " << k + 1 << ": rough estimate (35) vs the true q_l";
  }
  EXPECT_LT(ra.errors.motor_tcp_rms_mm, 2.0);
  EXPECT_LT(ra.errors.kkf_tcp_rms_mm, ra.errors.motor_tcp_rms_mm);
  // Before the compliance / accelerometer-bias fit (load_estimator.hpp) 0.695 / 0.845 = 0.82:
  // the rough estimate's near-constant offset (nominal K̂_J times the gravity torque) passed
  // through the KKF. With the fit 0.289 / 0.845 = 0.34 (gyro-aided IDK with the fit 0.625 mm:
  // the gyro bias makes its double integral drift 2 mrad on joints 3 and 5 and spoils θ).
  // Noise seeds 11–14 on this robot: 0.275–0.282 mm. Other robots (ILCAN_EST_SEED) do not all
  // gain: see load_estimator.hpp, "Compliance".
  EXPECT_LT(ra.errors.kkf_tcp_rms_mm, 0.3 * ra.errors.motor_tcp_rms_mm);  // 0.36 before issue 19
  EXPECT_LT(ra.errors.kkf_tcp_rms_mm, 0.8 * rp.errors.kkf_tcp_rms_mm);
  // Issue 19: 0.261 mm (smoothed Coulomb sign) → 0.211 / 0.839 mm (motor-inertia and Coulomb
  // fit). Target of issue 6/8/19 (not met yet): KKF-EM <= 1/5 of motor-only.
  if (ra.errors.kkf_tcp_rms_mm > 0.2 * ra.errors.motor_tcp_rms_mm)
    std::printf("open: KKF-EM/motor-only = %.2f (target 0.2)\n",
                ra.errors.kkf_tcp_rms_mm / ra.errors.motor_tcp_rms_mm);
}

// A short run (the vcan test's 1 s line): the deflection z is nearly its static part, collinear
// with the fit's constant, and the unbounded compliance fit goes wild — on robot seed 2 it took
// θ = −1.03 on joint 3, the fused TCP estimate 5.0 mm from the tracker against 1.0 mm
// motor-only. A θ beyond EstimatorOptions::compliance_limit is held at 0 and the fit redone.
// Since the controller commands 0 Nm until every drive is enabled (issue 14), seed 2's run no
// longer produces such a θ; robot seed 4 does (3.14 mm without the limit, 0.626 mm with it,
// 0.637 mm motor-only). Seeds 1, 7, 8 behave alike; seeds 5 and 6 are open (issue 19: KKF-EM
// 2.4–2.7 mm against 0.4–0.5 mm motor-only, no θ beyond the limit).
TEST(EstimatorLockstep, ShortLineCompliancesStayPlausibleAndFusionDoesNotHurt) {
  const auto cfg =
      config::load_robot_config(std::string(ILCAN_SOURCE_DIR) + "/config/default.yaml");
  const model::RobotModel robot = model::RobotModel::from_config(cfg);
  const double T = static_cast<double>(cfg.control_period_us) * 1e-6;
  const model::JointTrajectory traj = model::make_trajectory(
      robot, config::load_trajectory(std::string(ILCAN_SOURCE_DIR) + "/tests/data/line-5cm.yaml"),
      T);
  const control::Tables tables = ilc::initial_tables(cfg, robot, traj);
  sim::PhysicsOptions po;
  po.seed = 4;
  po.noise_seed = 1000003;
  po.initial_q_l = traj.derivative[0].col(0);
  const std::string dir = std::string(ILCAN_BINARY_DIR) + "/estimator-line";
  const TruthRun truth = run_with_truth(cfg, tables, po, dir);
  ASSERT_GT(truth.play_start, 0);
  study::AnalysisOptions ao;
  ao.play_start = static_cast<std::size_t>(truth.play_start);
  const study::RunAnalysis ra =
      study::analyse_run(cfg, robot, traj, tables, dir + "/trace.log", dir + "/tracker.csv", ao);
  ASSERT_TRUE(ra.errors.have_tracker);
  bool rejected = false;
  for (const auto& f : ra.estimate.fit) {
    EXPECT_LE(std::abs(f.compliance_correction), ao.estimator.compliance_limit);
    rejected = rejected || f.compliance_rejected;
  }
  EXPECT_TRUE(rejected) << "no compliance beyond the limit on this run: the case is gone";
  std::printf("line: KKF-EM %.3f mm, motor-only %.3f mm\n", ra.errors.kkf_tcp_rms_mm,
              ra.errors.motor_tcp_rms_mm);
  // Measured 0.626 vs 0.637 mm; without the limit 3.14 mm (ILCAN_EST_NO_LIMIT=1 prints it).
  EXPECT_LT(ra.errors.kkf_tcp_rms_mm, 1.1 * ra.errors.motor_tcp_rms_mm);
  if (std::getenv("ILCAN_EST_NO_LIMIT")) {
    study::AnalysisOptions free = ao;
    free.estimator.compliance_limit = 0;
    std::printf("line without the limit: KKF-EM %.3f mm\n",
                study::analyse_run(cfg, robot, traj, tables, dir + "/trace.log",
                                   dir + "/tracker.csv", free).errors.kkf_tcp_rms_mm);
  }
}
