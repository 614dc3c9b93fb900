// From one run's files to estimates and errors (run_analysis.hpp).
#include "ilcan/study/run_analysis.hpp"

#include <charconv>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "ilcan/io/atomic_file.hpp"
#include "ilcan/ilc/feedforward.hpp"
#include "ilcan/model/elastic_joint.hpp"
#include "ilcan/model/kinematics.hpp"
#include "ilcan/sim/sensors.hpp"

namespace ilcan::study {

namespace {

//! Central second difference of a joint-valued tables column (ends: one-sided) [rad/s²].
model::JointSeries second_difference(const model::JointSeries& q, double T) {
  model::JointSeries a = model::JointSeries::Zero(model::kJoints, q.cols());
  const Eigen::Index M = q.cols();
  for (Eigen::Index j = 1; j + 1 < M; ++j) a.col(j) = (q.col(j + 1) - 2.0 * q.col(j) + q.col(j - 1)) / (T * T);
  if (M >= 3) {
    a.col(0) = a.col(1);
    a.col(M - 1) = a.col(M - 2);
  }
  return a;
}

}  // namespace

RunAnalysis analyse_run(const config::RobotConfig& cfg, const model::RobotModel& robot,
                        const model::JointTrajectory& traj, const control::Tables& tables,
                        const std::string& trace_path, const std::string& tracker_csv,
                        const AnalysisOptions& options) {
  RunAnalysis out;
  estimation::TraceOptions to;
  to.bus_interfaces = options.bus_interfaces;
  to.time_scale = options.time_scale;
  const estimation::TraceSamples all = estimation::read_trace(cfg, trace_path, to);
  const std::size_t M = tables.header.samples;
  if (traj.samples() != M)
    throw std::invalid_argument("run analysis: the tables have " + std::to_string(M) +
                                " samples, the trajectory '" + traj.name + "' " +
                                std::to_string(traj.samples()) +
                                " — the trace belongs to another trajectory");
  std::size_t p = 0;
  if (options.play_start) {
    p = *options.play_start;
  } else {
    const std::size_t e = estimation::first_enabled_sample(all);
    if (e >= all.samples())
      throw std::runtime_error(trace_path + ": no sample where every drive is in operation enabled"
                               " — the table never played");
    p = e + kPlayDelaySamples + options.settle_cycles;
  }
  out.play_start = p;
  out.samples = estimation::crop_to_run(all, p, M);
  const estimation::TraceSamples& s = out.samples;
  const double T = s.period_s;

  estimation::EstimatorInput in;
  in.period_s = T;
  in.q_m = s.q_m;
  // τ_m of eq. (35): the commanded torque (the paper: "command or measured"), the torque that
  // acts from SYNC j to j+1 — a CiA 402 drive in CST applies the RPDO received before SYNC j at
  // SYNC j (sim/robot_physics.hpp; the drive's torque actual in the TPDO of SYNC j is the one of
  // the period before, tau_act(j) = tau_cmd(j−1)).
  in.tau_m = s.tau_cmd;
  in.qdd_md = second_difference(ilc::series_from_column(tables.reference_rad, M), T);
  in.f_S = s.f_S;
  in.w_S = s.w_S;
  out.estimate = estimation::estimate_load_states(robot, model::elastic_joints(cfg), in,
                                                  options.estimator);
  const estimation::EstimatorResult& est = out.estimate;
  out.measured.q_l = est.q_l;
  out.measured.qd_l = est.qd_l;
  out.measured.qdd_l = est.qdd_l;
  out.measured.q_m = s.q_m;
  out.measured.qd_m = s.qd_m;
  out.measured.tau_cmd_Nm = s.tau_cmd;
  out.measured.q_l_std = est.q_l_std;  // the estimator's own uncertainty (per-joint trust)

  // IMU: measured specific force against the one the desired motion gives (eq. 41).
  model::ModelWorkspace ws(robot);
  double imu_sq = 0;
  for (std::size_t j = 0; j < M; ++j) {
    const auto c = static_cast<Eigen::Index>(j);
    const model::Vector3d f_des = model::specific_force_S(
        robot, ws, traj.derivative[0].col(c), traj.derivative[1].col(c), traj.derivative[2].col(c));
    imu_sq += (s.f_S.col(c) - f_des).squaredNorm();
  }
  out.errors.imu_rms_mps2 = std::sqrt(imu_sq / static_cast<double>(M));

  if (!tracker_csv.empty()) {
    const std::vector<sim::TrackerSample> track = sim::read_tracker_csv(tracker_csv);
    out.p_tracker.resize(3, static_cast<Eigen::Index>(M));
    double sq = 0, mx = 0, kkf = 0, motor = 0;
    for (std::size_t j = 0; j < M; ++j) {
      // Tracker row r holds the state at SYNC r + 1 (robot_physics.hpp): trace sample i ↔ r = i−1.
      const std::size_t i = s.first_sample + j;
      if (i == 0 || i - 1 >= track.size())
        throw std::runtime_error(tracker_csv + ": no tracker row for trace sample " +
                                 std::to_string(i) + " (the tracker has " +
                                 std::to_string(track.size()) + " rows)");
      const sim::TrackerSample& r = track[i - 1];
      if (std::abs(r.t_s - static_cast<double>(i) * T) > 0.25 * T)
        throw std::runtime_error(tracker_csv + ": row " + std::to_string(i) + " is at t = " +
                                 std::to_string(r.t_s) + " s, expected " +
                                 std::to_string(static_cast<double>(i) * T) + " s");
      const auto c = static_cast<Eigen::Index>(j);
      out.p_tracker.col(c) = r.p_WE;
      const double e = (r.p_WE - traj.p_WE.col(c)).norm();
      sq += e * e;
      mx = std::max(mx, e);
      kkf += (est.p_WE.col(c) - r.p_WE).squaredNorm();
      motor += (est.p_WE_rough.col(c) - r.p_WE).squaredNorm();
    }
    const double n = static_cast<double>(M);
    out.errors.tcp_rms_mm = 1e3 * std::sqrt(sq / n);
    out.errors.tcp_max_mm = 1e3 * mx;
    out.errors.kkf_tcp_rms_mm = 1e3 * std::sqrt(kkf / n);
    out.errors.motor_tcp_rms_mm = 1e3 * std::sqrt(motor / n);
    out.errors.have_tracker = true;
  }
  return out;
}

namespace {
void put(std::string& b, double v) {
  char buf[40];
  const auto r = std::to_chars(buf, buf + sizeof buf, v, std::chars_format::general, 9);
  b.append(buf, r.ptr);
}
}  // namespace

void write_run_csv(const std::string& path, const model::JointTrajectory& traj,
                   const model::RobotModel& robot, const RunAnalysis& run) {
  std::string b =
      "t_s,ref_y_mm,ref_z_mm,ref_x_mm,tracker_y_mm,tracker_z_mm,tracker_x_mm,kkf_y_mm,kkf_z_mm,"
      "kkf_x_mm,motor_y_mm,motor_z_mm,motor_x_mm,tcp_err_mm,imu_fx,imu_fy,imu_fz,imu_des_fx,"
      "imu_des_fy,imu_des_fz\n";
  model::ModelWorkspace ws(robot);
  const Eigen::Index M = static_cast<Eigen::Index>(traj.samples());
  const bool trk = run.p_tracker.cols() == M;
  for (Eigen::Index j = 0; j < M; ++j) {
    put(b, static_cast<double>(j) * traj.period_s);
    const auto yzx = [&](const model::Vector3d& p) {
      for (int a : {1, 2, 0}) {
        b += ',';
        put(b, 1e3 * p(a));
      }
    };
    yzx(traj.p_WE.col(j));
    yzx(trk ? model::Vector3d(run.p_tracker.col(j)) : model::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN()));
    yzx(run.estimate.p_WE.col(j));
    yzx(run.estimate.p_WE_rough.col(j));
    b += ',';
    put(b, trk ? 1e3 * (run.p_tracker.col(j) - traj.p_WE.col(j)).norm() : std::numeric_limits<double>::quiet_NaN());
    const model::Vector3d f_des = model::specific_force_S(
        robot, ws, traj.derivative[0].col(j), traj.derivative[1].col(j), traj.derivative[2].col(j));
    for (int a = 0; a < 3; ++a) {
      b += ',';
      put(b, run.samples.f_S(a, j));
    }
    for (int a = 0; a < 3; ++a) {
      b += ',';
      put(b, f_des(a));
    }
    b += '\n';
  }
  io::write_file_atomically(path, b);
}

}  // namespace ilcan::study
