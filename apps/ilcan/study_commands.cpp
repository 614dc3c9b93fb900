// ilcan tables init | estimate | learn | experiment — the offline learning loop on the command
// line (study/, ilc/, estimation/ do the work; this file only parses, prints and writes).
#include <algorithm>
#include <array>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "commands.hpp"
#include "vcan_experiment.hpp"
#include "ilcan/config/robot_config.hpp"
#include "ilcan/config/trajectory_config.hpp"
#include "ilcan/control/tables.hpp"
#include "ilcan/io/atomic_file.hpp"
#include "ilcan/estimation/estimate_csv.hpp"
#include "ilcan/estimation/estimator_report.hpp"
#include "ilcan/ilc/feedforward.hpp"
#include "ilcan/ilc/learn.hpp"
#include "ilcan/ilc/learn_state.hpp"
#include "ilcan/ilc/q_choice.hpp"
#include "ilcan/model/robot_model.hpp"
#include "ilcan/model/trajectory.hpp"
#include "ilcan/study/experiment.hpp"
#include "ilcan/study/run_analysis.hpp"

namespace ilcan::app {

namespace {

std::vector<std::string> split(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ','))
    if (!item.empty()) out.push_back(item);
  return out;
}

std::vector<std::string> split_words(const std::string& s) {
  std::vector<std::string> out;
  std::istringstream ss(s);
  for (std::string w; ss >> w;) out.push_back(w);
  return out;
}

// --time-scale of `ilcan estimate` / `ilcan learn`: the trace was run in slow motion.
void add_time_scale(CLI::App* cmd, std::uint32_t& k) {
  cmd->add_option("--time-scale", k,
                  "the run was in slow motion (ilcan-rt --time-scale K against ilcan sim): judge "
                  "the trace's SYNC timing against K control periods")
      ->capture_default_str()
      ->check(CLI::Range(1, 100));
}

config::TrajectorySpec trajectory_of(const std::string& path) {
  return path.empty() ? config::default_square() : config::load_trajectory(path);
}

model::JointTrajectory make(const config::RobotConfig& cfg, const model::RobotModel& robot,
                            const std::string& path) {
  return model::make_trajectory(robot, trajectory_of(path),
                                static_cast<double>(cfg.control_period_us) * 1e-6);
}

// The learning options `ilcan learn` and `ilcan experiment` share (issue 18, item 6).
struct LearnFlags {
  std::vector<double> q_cutoff_scale;  // empty: kDefaultQCutoffScale (or --q-auto)
  bool q_auto = false;                 // --q-auto: chosen per joint by ilc::choose_q
  bool trust = false;                  // --trust: per-joint trust in the estimate
  int q_order = 0;                     // 0: kDefaultQOrder (with --q-auto: 2 or 4)
  std::string update = std::string(ilc::to_string(ilc::UpdateForm::kIncrement));
  std::string gains = std::string(ilc::to_string(ilc::GainNorm::kLiteral));
};

void add_learn_flags(CLI::App* cmd, LearnFlags& f, bool q_only = false) {
  std::ostringstream q_default;  // the help names ilc::kDefaultQCutoffScale, never a copy of it
  q_default << ilc::kDefaultQCutoffScale[0];
  cmd->add_option("--q-cutoff", f.q_cutoff_scale,
                  "Q-filter cut-off as a multiple of each joint's first anti-resonance: one value "
                  "for every joint, or six comma separated (default " + q_default.str() + ")")
      ->delimiter(',')
      ->check(CLI::Range(0.05, 5.0));
  cmd->add_flag("--q-auto", f.q_auto,
                "Q chosen per joint: the largest cut-off and order with beta_r, beta_u (eq. 23, "
                "27) below 0.9 over the model uncertainty (K_J, M_m, M_n +-30 %; printed). "
                "Measured worse than the default on the virtual robot (the estimator, not beta, "
                "limits Q there: README)");
  cmd->add_option("--q-order", f.q_order,
                  "Butterworth order of the Q filter (2 or 4; default " +
                      std::to_string(ilc::kDefaultQOrder) + ", with --q-auto both are tried)")
      ->check(CLI::IsMember({2, 4}));
  if (q_only) return;
  cmd->add_flag("--trust", f.trust,
                "per joint, scale both gains by e^2/(e^2 + s^2): e the joint's RMS tracking "
                "error, s the estimator's own RMS standard deviation (beyond the paper)");
  cmd->add_option("--update", f.update,
                  "increment: x_k+1 = x_0 + Q(x_k - x_0) + gamma L Q e, Q only on what was "
                  "learned (beyond the paper); literal: eq. (29)-(30), Q x_k + gamma L Q e")
      ->capture_default_str()
      ->check(CLI::IsMember({"increment", "literal"}));
  cmd->add_option("--gains", f.gains,
                  "hybrid gains of eq. (31): literal: ||e_p||_2 on e_p as written; filtered: on "
                  "Q e_p (beyond the paper; measured no better on the virtual robot: README)")
      ->capture_default_str()
      ->check(CLI::IsMember({"filtered", "literal"}));
}

//! The six cut-off scales of --q-cutoff (the default when not given).
std::array<double, model::kJoints> q_cutoff_scales(const LearnFlags& f) {
  std::array<double, model::kJoints> out = ilc::kDefaultQCutoffScale;
  if (f.q_cutoff_scale.size() == 1)
    out.fill(f.q_cutoff_scale[0]);
  else if (f.q_cutoff_scale.size() == out.size())
    std::copy(f.q_cutoff_scale.begin(), f.q_cutoff_scale.end(), out.begin());
  else if (!f.q_cutoff_scale.empty())
    throw UserError("--q-cutoff: " + std::to_string(f.q_cutoff_scale.size()) +
                    " values; expected 1 (every joint) or " + std::to_string(out.size()) +
                    " (one per joint)");
  return out;
}

//! The flags as the study's options (the same reading for `ilcan learn` and the study).
void apply_learn_flags(const LearnFlags& f, study::ExperimentOptions& o) {
  if (f.q_auto && !f.q_cutoff_scale.empty())
    throw UserError("--q-auto and --q-cutoff: give one of them");
  o.auto_q = f.q_auto;
  o.q_cutoff_scale = q_cutoff_scales(f);
  o.q_order = f.q_order != 0 ? f.q_order : ilc::kDefaultQOrder;
  if (f.q_order != 0) o.auto_q_orders = {f.q_order};
  o.update = ilc::parse_update_form(f.update);
  o.trust = f.trust;
  o.gain_norm = ilc::parse_gain_norm(f.gains);
}

// io::refuse_output_over_input as the command line's error.
void no_output_over_input(const std::string& flag, const std::string& out,
                          std::initializer_list<std::pair<std::string_view, std::string_view>> in) {
  try {
    io::refuse_output_over_input(flag, out, in);
  } catch (const std::invalid_argument& e) {
    throw UserError(e.what());
  }
}

//! Where tables T written before the tables carried their learn state kept it: T.ilc.yaml.
std::string legacy_state_path(const std::string& tables) { return tables + ".ilc.yaml"; }

//! The state to learn on from tables T_k: the one T_k carries (written with it by one rename),
//! else a legacy T_k.ilc.yaml beside it, else a fresh state (iteration-0 tables).
ilc::LearnState learn_state_for(const control::Tables& tables, const std::string& path,
                                ilc::Setting setting) {
  try {
    if (auto s = ilc::learn_state_of(tables)) return *s;
    const std::string legacy = legacy_state_path(path);
    if (std::filesystem::exists(legacy)) {
      std::printf("note: %s carries no learn state; read the older state file %s (T_k+1 "
                  "carries its state inside)\n",
                  path.c_str(), legacy.c_str());
      return ilc::read_learn_state(legacy);
    }
  } catch (const ilc::LearnStateError& e) {
    throw UserError(e.what());
  }
  return ilc::initial_learn_state(setting);
}

std::string json_report(const ilc::LearnReport& rep, const study::RunAnalysis& ra) {
  std::ostringstream s;
  s << "{\n  \"iteration\": " << rep.iteration << ",\n  \"setting\": \""
    << ilc::to_string(rep.setting) << "\",\n  \"joints\": [";
  for (std::size_t j = 0; j < rep.joints.size(); ++j) {
    const auto& r = rep.joints[j];
    s << (j ? "," : "") << "\n    {\"joint\": " << j + 1 << ", \"rms_load_rad\": " << r.rms_load_rad
      << ", \"max_load_rad\": " << r.max_load_rad << ", \"rms_motor_rad\": " << r.rms_motor_rad
      << ", \"max_motor_rad\": " << r.max_motor_rad << ", \"ep_rms\": " << r.ep_rms
      << ", \"ep_filtered_rms\": " << r.ep_filtered_rms << ", \"ep_norm2\": " << r.ep_norm2
      << ", \"gamma_r\": " << r.gains.gamma_r << ", \"gamma_u\": " << r.gains.gamma_u
      << ", \"q_cutoff_hz\": " << r.q_cutoff_hz << ", \"trust\": " << r.trust
      << ", \"estimate_std_rad\": " << r.estimate_std_rad << "}";
  }
  s << "\n  ],\n  \"tcp_rms_mm\": " << (ra.errors.have_tracker ? ra.errors.tcp_rms_mm : -1)
    << ",\n  \"tcp_max_mm\": " << (ra.errors.have_tracker ? ra.errors.tcp_max_mm : -1)
    << ",\n  \"imu_rms_mps2\": " << ra.errors.imu_rms_mps2
    << ",\n  \"estimator_max_condition\": " << ra.estimate.max_condition_number << "\n}\n";
  return s.str();
}

}  // namespace

void add_study_commands(CLI::App& app) {
  // --- ilcan tables init -------------------------------------------------------------------
  auto* tables_cmd = app.add_subcommand("tables", "Tables files the real-time controller plays");
  tables_cmd->require_subcommand(1);
  auto* init = tables_cmd->add_subcommand(
      "init",
      "Writes the iteration-0 tables (eq. 9-13): the nominal feedforward of a trajectory "
      "(default: the paper's 10 cm square in the Y-Z plane).");
  struct InitArgs {
    std::string config = "config/default.yaml", trajectory, out;
    LearnFlags flags;
  };
  auto ia = std::make_shared<InitArgs>();
  init->add_option("--config", ia->config, "Robot configuration (YAML)")->capture_default_str();
  init->add_option("--trajectory", ia->trajectory,
                   "Trajectory file (YAML, see config/trajectories/); default: the square");
  init->add_option("--out", ia->out, "Tables file to write (atomically)")->required();
  add_learn_flags(init, ia->flags, true);  // only to print the Q choice that learning will make
  init->callback([ia] {
    no_output_over_input("--out", ia->out, {{"--config", ia->config}, {"--trajectory", ia->trajectory}});
    const auto cfg = config::load_robot_config(ia->config);
    const auto robot = model::RobotModel::from_config(cfg);
    const auto traj = make(cfg, robot, ia->trajectory);
    const control::Tables t = ilc::initial_tables(cfg, robot, traj);
    control::write_tables(ia->out, t);
    std::printf("wrote %s: trajectory '%s', %zu samples (%.3f s), iteration 0\n", ia->out.c_str(),
                traj.name.c_str(), t.header.samples,
                static_cast<double>(t.header.samples) * t.header.sample_period_s);
    // The Q `ilcan learn` will choose for this trajectory (same flags, same rule).
    study::ExperimentOptions eo;
    apply_learn_flags(ia->flags, eo);
    for (const ilc::Setting s : {ilc::Setting::kHybridLoad, ilc::Setting::kHybridMotor}) {
      std::array<ilc::QChoice, model::kJoints> choice{};
      const ilc::LearnOptions lo = study::learn_options(cfg, robot, traj, s, eo, &choice);
      if (eo.auto_q) {
        std::printf("Q chosen per joint for %s-side learning:\n%s",
                    ilc::learns_load_side(s) ? "load" : "motor", ilc::describe(choice, cfg).c_str());
      } else {
        std::printf("Q of --q-cutoff (%s-side learning) [Hz] / order:",
                    ilc::learns_load_side(s) ? "load" : "motor");
        for (std::size_t j = 0; j < lo.q_cutoff_hz.size(); ++j)
          std::printf(" %.2f/%d", lo.q_cutoff_hz[j], lo.q_orders[j] ? lo.q_orders[j] : lo.q_order);
        std::printf("\n");
        break;  // the same for both sides
      }
    }
  });

  // --- ilcan estimate ------------------------------------------------------------------------
  auto* est = app.add_subcommand(
      "estimate",
      "Estimates the load-side joint states of a run from its candump trace: motor encoders "
      "(eq. 35) fused with the end-effector accelerometer (eq. 37-41) by a kinematic Kalman "
      "filter tuned by EM (eq. 42-43). Writes a CSV and prints a summary.");
  struct EstArgs {
    std::string config = "config/default.yaml", trace, tables, trajectory, out, tracker, bus, report;
    std::uint32_t time_scale = 1;
    int em_iterations = estimation::EmOptions{}.max_iterations;
    double em_tol = estimation::EmOptions{}.tolerance_per_sample;
    std::string coulomb_sign = "smoothed";
    std::string gyro = "default", imu_latency = "default", imu_rest_bias = "default";
    double imu_delay_ms = 0;
    bool paper = false;
    std::string motor_fit = "default";
    bool idk_per_joint = false;
    double idk_observability = -1;
  };
  auto ea = std::make_shared<EstArgs>();
  est->add_option("--config", ea->config, "Robot configuration (YAML)")->capture_default_str();
  est->add_option("--trace", ea->trace, "candump -l trace of the run")->required();
  est->add_option("--desired,--tables", ea->tables,
                  "Tables the run played (their reference gives the desired motor acceleration "
                  "and which trace samples belong to the table)")
      ->required();
  est->add_option("--trajectory", ea->trajectory, "Trajectory file (default: the square)");
  est->add_option("--tracker", ea->tracker, "Ground-truth tracker CSV, to report the TCP error");
  est->add_option("--bus", ea->bus,
                  "Interface names of the configured buses in the trace, in order (vcan0,vcan1,...)");
  est->add_option("--out", ea->out, "Estimate CSV to write")->required();
  est->add_option("--report", ea->report,
                  "JSON file of the estimator's diagnostics to write (per joint: EM iterations, "
                  "log-likelihood, Q, R, x1, P1, theta, biases; the IMU latency and biases)");
  add_time_scale(est, ea->time_scale);
  est->add_option("--em-iterations", ea->em_iterations,
                  "EM iterations at most per joint (eq. 43); 0 runs the KKF at its start values")
      ->capture_default_str()
      ->check(CLI::Range(0, 100000));
  est->add_option("--em-tol", ea->em_tol,
                  "EM stops when an iteration gains less log-likelihood than this per sample")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  est->add_option("--coulomb-sign", ea->coulomb_sign,
                  "sgn of eq. (35)'s Coulomb term: smoothed (the feedforward's) or exact (the "
                  "paper's)")
      ->capture_default_str()
      ->check(CLI::IsMember({"smoothed", "exact"}));
  est->add_option("--gyro", ea->gyro,
                  "the gyroscope in the estimator: on, off, or default")
      ->capture_default_str()
      ->check(CLI::IsMember({"on", "off", "default"}));
  est->add_option("--imu-latency", ea->imu_latency,
                  "compensate the IMU latency estimated by alignment (it is always estimated and printed): on, off, default (off)")
      ->capture_default_str()
      ->check(CLI::IsMember({"on", "off", "default"}));
  est->add_option("--imu-delay-ms", ea->imu_delay_ms,
                  "the IMU's known delay, read that much later before anything else [ms]: its "
                  "configured filter's group delay, sampling and transport (ADIS16400, 4 taps at "
                  "819.2 SPS, 0.5 ms transport: 4.77; `ilcan experiment` sets it from the preset)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 100.0));
  est->add_option("--imu-rest-bias", ea->imu_rest_bias,
                  "remove the IMU biases measured on the rest phases: on, off, default")
      ->capture_default_str()
      ->check(CLI::IsMember({"on", "off", "default"}));
  est->add_option("--fit-motor", ea->motor_fit,
                  "also fit the motor-inertia and Coulomb parts of eq. (35)'s deflection: on, off, "
                  "default")
      ->capture_default_str()
      ->check(CLI::IsMember({"on", "off", "default"}));
  est->add_flag("--idk-per-joint", ea->idk_per_joint,
                "run both IDK forms and take per joint the one whose fit leaves the smaller "
                "residual (needs the gyroscope in the trace)");
  est->add_option("--idk-observability", ea->idk_observability,
                  "per joint: the accelerometer-only IDK where the accelerometer observes the "
                  "joint at least this much (0..1), the gyro-aided one elsewhere; 0: off");
  est->add_flag("--paper", ea->paper,
                "the paper's eq. (35)-(43) literally: exact sgn, desired motor acceleration, "
                "accelerometer only, no fits, white-noise KKF with EM on x1, P1, Q, R");
  est->callback([ea] {
    no_output_over_input("--out", ea->out,
                         {{"--trace", ea->trace}, {"--tables", ea->tables}, {"--config", ea->config},
                          {"--tracker", ea->tracker}});
    if (!ea->report.empty())
      no_output_over_input("--report", ea->report,
                           {{"--trace", ea->trace}, {"--tables", ea->tables},
                            {"--config", ea->config}, {"--tracker", ea->tracker}, {"--out", ea->out}});
    const auto cfg = config::load_robot_config(ea->config);
    const auto robot = model::RobotModel::from_config(cfg);
    const auto traj = make(cfg, robot, ea->trajectory);
    const auto tables = control::load_tables(ea->tables, cfg);
    study::AnalysisOptions ao;
    ao.bus_interfaces = split(ea->bus);
    ao.time_scale = ea->time_scale;
    estimation::EstimatorOptions& eo = ao.estimator;
    if (ea->paper) eo = estimation::paper_estimator_options();
    eo.em.max_iterations = ea->em_iterations;
    eo.em.tolerance_per_sample = ea->em_tol;
    if (ea->coulomb_sign == "exact") eo.rough.coulomb_sign = estimation::CoulombSign::kExact;
    if (ea->gyro != "default") eo.idk.use_gyroscope = ea->gyro == "on";
    if (ea->imu_latency != "default") eo.compensate_imu_latency = ea->imu_latency == "on";
    eo.imu_known_delay_s = 1e-3 * ea->imu_delay_ms;
    if (ea->idk_per_joint) eo.select_idk_per_joint = true;
    if (ea->idk_observability >= 0) eo.idk_observability_threshold = ea->idk_observability;
    if (ea->motor_fit != "default") eo.fit_motor_parameters = ea->motor_fit == "on";
    if (ea->imu_rest_bias != "default") eo.calibrate_imu = ea->imu_rest_bias == "on";
    const auto ra = study::analyse_run(cfg, robot, traj, tables, ea->trace, ea->tracker, ao);
    estimation::write_estimate_csv(ea->out, ra.estimate);
    if (!ea->report.empty()) {
      std::string json = "{\"estimator\": " + estimation::estimator_report_json(ra.estimate, eo);
      if (ra.errors.have_tracker) {
        char buf[160];
        std::snprintf(buf, sizeof buf, ", \"kkf_em_tcp_rms_mm\": %.9g, \"motor_tcp_rms_mm\": %.9g",
                      ra.errors.kkf_tcp_rms_mm, ra.errors.motor_tcp_rms_mm);
        json += buf;
      }
      io::write_file_atomically(ea->report, json + "}\n");
    }
    std::cout << estimation::summary(ra.estimate);
    if (ra.errors.have_tracker)
      std::printf("TCP against the tracker: KKF-EM %.3f mm rms, motor encoders only %.3f mm rms\n",
                  ra.errors.kkf_tcp_rms_mm, ra.errors.motor_tcp_rms_mm);
    std::printf("wrote %s (%zu samples from trace sample %zu)\n", ea->out.c_str(),
                ra.samples.samples(), ra.play_start);
  });

  // --- ilcan learn ---------------------------------------------------------------------------
  auto* learn = app.add_subcommand(
      "learn",
      "One iteration of the hybrid two-stage ILC: decode and estimate the trace of run k on "
      "tables T_k, update the reference and the torque (eq. 29-31), and write T_k+1 atomically "
      "(T_k is never touched; a refused step writes nothing). T_k+1 carries the learning state "
      "(gains, best error) in its header, so tables and state are one file, written by one "
      "rename.");
  struct LearnArgs {
    std::string config = "config/default.yaml", trace, tables, setting = "RefILC(L)+TrqILC(L)",
                out, report, trajectory, bus;
    bool no_guard = false;
    double guard_factor = 2.0;
    std::uint32_t time_scale = 1;
    LearnFlags flags;
  };
  auto la = std::make_shared<LearnArgs>();
  learn->add_option("--config", la->config, "Robot configuration (YAML)")->capture_default_str();
  learn->add_option("--trace", la->trace, "candump -l trace of run k")->required();
  learn->add_option("--tables", la->tables, "Tables T_k that run k played")->required();
  learn->add_option("--setting", la->setting,
                    "RefILC(L) | TrqILC(L) | RefILC(L)+TrqILC(L) | RefILC(M)+TrqILC(M)")
      ->capture_default_str();
  learn->add_option("--out", la->out, "Tables T_k+1 to write")->required();
  learn->add_option("--report", la->report, "JSON report of run k to write");
  learn->add_option("--trajectory", la->trajectory, "Trajectory file (default: the square)");
  learn->add_option("--bus", la->bus, "Interface names of the configured buses in the trace");
  learn->add_flag("--no-guard", la->no_guard,
                  "Learn even when the error grew beyond the guard factor of the best run");
  learn->add_option("--guard-factor", la->guard_factor, "Divergence guard factor")
      ->capture_default_str();
  add_time_scale(learn, la->time_scale);
  add_learn_flags(learn, la->flags);
  learn->callback([la] {
    // An output over an input would destroy T_k or the trace (the help promises T_k is never
    // touched): refused before anything is read.
    no_output_over_input("--out", la->out,
                         {{"--tables", la->tables}, {"--trace", la->trace}, {"--config", la->config},
                          {"--report", la->report}});
    no_output_over_input("--report", la->report,
                         {{"--tables", la->tables}, {"--trace", la->trace}, {"--config", la->config}});
    const auto cfg = config::load_robot_config(la->config);
    const auto robot = model::RobotModel::from_config(cfg);
    const auto traj = make(cfg, robot, la->trajectory);
    const auto tables = control::load_tables(la->tables, cfg);
    if (tables.header.trajectory != traj.name)
      throw UserError(la->tables + ": tables of trajectory '" + tables.header.trajectory +
                      "', the run is of '" + traj.name + "' (use --trajectory)");
    const ilc::Setting setting = ilc::parse_setting(la->setting);
    const ilc::LearnState state = learn_state_for(tables, la->tables, setting);
    study::AnalysisOptions ao;
    ao.bus_interfaces = split(la->bus);
    ao.time_scale = la->time_scale;
    const auto ra = study::analyse_run(cfg, robot, traj, tables, la->trace, "", ao);
    study::ExperimentOptions eo;  // the study's reading of the flags, for the same tables
    apply_learn_flags(la->flags, eo);
    std::array<ilc::QChoice, model::kJoints> choice{};
    ilc::LearnOptions lo = study::learn_options(cfg, robot, traj, setting, eo, &choice);
    if (eo.auto_q)
      std::printf("Q chosen per joint (%s learning):\n%s",
                  ilc::learns_load_side(setting) ? "load-side" : "motor-side",
                  ilc::describe(choice, cfg).c_str());
    lo.clamp_feedforward = false;  // a deployed robot's tables are refused beyond the limits
    lo.divergence_guard = !la->no_guard;
    lo.divergence_factor = la->guard_factor;
    ilc::LearnResult r;
    try {
      r = ilc::learn_step(cfg, robot, traj, tables, state, setting, ra.measured, lo);
    } catch (const ilc::DivergenceError& e) {
      throw UserError(std::string("learning refused, ") + la->tables +
                      " stays the last good tables: " + e.what());
    }
    control::write_tables(la->out, r.tables);  // with r.state in its header: one rename
    if (!la->report.empty()) io::write_file_atomically(la->report, json_report(r.report, ra));
    std::printf("run %u (%s): load error rms [mrad]", r.report.iteration,
                std::string(ilc::to_string(setting)).c_str());
    for (const auto& j : r.report.joints) std::printf(" %.3f", 1e3 * j.rms_load_rad);
    std::printf("\n");
    std::printf("update %s, gains (31) %s, Q cut-off [Hz] / order", to_string(lo.update).data(),
                to_string(lo.gain_norm).data());
    for (const auto& j : r.report.joints) std::printf(" %.2f/%d", j.q_cutoff_hz, j.q_order);
    std::printf("\n");
    if (lo.trust) {
      std::printf("trust per joint (estimate sigma / load error rms [mrad]):");
      for (const auto& j : r.report.joints)
        std::printf(" %.2f (%.3f/%.3f)", j.trust, 1e3 * j.estimate_std_rad, 1e3 * j.rms_load_rad);
      std::printf("\n");
    }
    for (const auto& w : r.report.convergence.warnings) std::printf("warning: %s\n", w.c_str());
    std::printf("wrote %s (iteration %u)\n", la->out.c_str(), r.tables.header.iteration);
  });

  // --- ilcan experiment ----------------------------------------------------------------------
  auto* ex = app.add_subcommand(
      "experiment",
      "The paper's study on the virtual robot: for each ILC setting, run 0 on the initial "
      "tables and N learning iterations, each run the real controller in lockstep with the "
      "simulated elastic robot. Prints a table and writes results.json and every run's trace, "
      "tracker CSV, tables and estimate to --out.");
  struct ExArgs {
    std::string config = "config/default.yaml", settings = "all", out = "ilcan-study",
                bus = "sim", trajectory, rt, rt_args, sim_args;
    int iterations = 10, jobs = 2;
    bool identify = false;
    std::uint32_t time_scale = 1;
    std::uint64_t seed = 1;
    double mismatch = 1.0, run_timeout_s = 300;
    std::string realism = "real";  // issue 17: the realistic robot; `paper` is the study before it
    RealismEffectFlags effects;
    std::optional<double> imu_delay_ms;
    bool force = false;
    LearnFlags flags;
  };
  auto xa = std::make_shared<ExArgs>();
  ex->add_option("--config", xa->config, "Robot configuration (YAML)")->capture_default_str();
  ex->add_option("--settings", xa->settings, "Comma-separated setting names, or 'all'")
      ->capture_default_str();
  ex->add_option("--iterations", xa->iterations, "Learning iterations after run 0")
      ->capture_default_str();
  ex->add_option("--seed", xa->seed, "Selects the true robot and the noise")->capture_default_str();
  ex->add_option("--mismatch", xa->mismatch, "True-vs-nominal mismatch scale (0 = nominal)")
      ->capture_default_str();
  ex->add_option("--realism", xa->realism,
                 "How real the virtual robot is: real (the default: backlash, stiction, "
                 "an ADIS16400-class IMU, kinematic errors), paper (the paper-like robot of the "
                 "study before issue 17) or ideal (the nominal robot up to --mismatch); README, "
                 "\"How real the virtual robot is\"")
      ->capture_default_str()
      ->check(CLI::IsMember({"ideal", "paper", "real"}));
  xa->effects.add_to(ex);
  ex->add_option("--imu-delay-ms", xa->imu_delay_ms,
                 "IMU delay the estimator compensates [ms] (default: the configured delay of the "
                 "preset's IMU: its Bartlett FIR's group delay, sampling and transport, 4.77 ms "
                 "on real, 0 on ideal and paper; 0: none, the paper)")
      ->check(CLI::Range(0.0, 100.0));
  ex->add_option("--out", xa->out,
                 "Output directory: written as a new directory beside it and renamed into "
                 "place when the study is complete (a failed or killed study leaves the old one)")
      ->capture_default_str();
  ex->add_flag("--force", xa->force,
               "Replace an --out that exists and is not empty (swapped for the new results "
               "when they are complete, then removed)");
  ex->add_option("--bus", xa->bus,
                 "sim: the in-process lockstep (bit-for-bit repeatable); or the interfaces of "
                 "the configured buses, in order (vcan0,vcan1,vcan2): every run with real "
                 "processes there — `ilcan sim`, `candump -l`, `ilcan-rt` — and the learn step "
                 "on candump's capture; runs are sequential")
      ->capture_default_str();
  ex->add_option("--rt", xa->rt,
                 "with --bus <interfaces>: the ilcan-rt executable (default: beside ilcan, or "
                 "the build tree's, or PATH)");
  ex->add_option("--rt-args", xa->rt_args,
                 "with --bus <interfaces>: extra ilcan-rt arguments, space separated (e.g. "
                 "\"--priority 0 --feedback-timeout 100\")");
  ex->add_option("--sim-args", xa->sim_args,
                 "with --bus <interfaces>: extra `ilcan sim` arguments, space separated");
  ex->add_option("--run-timeout", xa->run_timeout_s,
                 "with --bus <interfaces>: interrupt ilcan-rt after this long [s]")
      ->capture_default_str();
  ex->add_option("--time-scale", xa->time_scale,
                 "with --bus <interfaces>: slow motion, for machines that cannot hold the "
                 "control period (an emulator): ilcan-rt cycles every K control periods of wall "
                 "time (ilcan-rt --time-scale K; the simulator steps per SYNC, so the robot is "
                 "the same) and the learn step judges the trace's timing against K periods")
      ->capture_default_str()
      ->check(CLI::Range(1, 100));
  ex->add_option("--jobs", xa->jobs, "Settings run in parallel")->capture_default_str();
  add_learn_flags(ex, xa->flags);
  ex->add_flag("--identify", xa->identify,
               "Start with an identification run (ilcan identify on the initial tables' trace): "
               "every setting then learns on the identified model (tool, motor parameters); "
               "--bus sim only");
  ex->add_option("--trajectory", xa->trajectory, "Trajectory file (default: the square)");
  ex->callback([xa] {
    if (xa->bus == "sim" && xa->time_scale != 1)
      throw UserError("experiment --time-scale: only with --bus <interfaces> (the lockstep has "
                      "no wall clock)");
    const auto cfg = config::load_robot_config(xa->config);
    std::optional<io::StagedDirectory> out;
    try {
      out.emplace(xa->out, xa->force);
    } catch (const std::invalid_argument& e) {
      throw UserError(std::string("experiment --out ") + e.what() +
                      (xa->force ? ""
                                 : "; give a new directory, or --force to replace it (the old "
                                   "one is removed only once the new results are complete)"));
    }
    study::ExperimentOptions o;
    if (xa->settings != "all")
      for (const auto& n : split(xa->settings)) o.settings.push_back(ilc::parse_setting(n));
    o.iterations = xa->iterations;
    o.seed = xa->seed;
    o.mismatch = xa->mismatch;
    o.realism = sim::parse_realism(xa->realism);
    o.realism_off = xa->effects.effects_off("experiment");
    if (xa->imu_delay_ms) o.imu_delay_s = 1e-3 * *xa->imu_delay_ms;
    o.out_dir = out->path();
    o.jobs = xa->jobs;
    apply_learn_flags(xa->flags, o);
    o.identify = xa->identify;
    if (o.identify && xa->bus != "sim")
      throw UserError("experiment --identify: only with --bus sim");
    o.trajectory = trajectory_of(xa->trajectory);
    o.progress = [](const std::string& line) { std::printf("%s\n", line.c_str()); std::fflush(stdout); };
    study::ExperimentResult r;
    if (xa->bus == "sim") {
      r = study::run_experiment(cfg, o);
    } else {
      VcanExperimentOptions vo;
      vo.study = o;
      vo.config_path = std::filesystem::absolute(xa->config).string();
      vo.buses = split(xa->bus);
      vo.ilcan_rt = xa->rt;
      vo.rt_args = split_words(xa->rt_args);
      vo.sim_args = split_words(xa->sim_args);
      vo.run_timeout_s = xa->run_timeout_s;
      vo.time_scale = xa->time_scale;
      std::printf("experiment on %s: ilcan sim + candump -l + ilcan-rt per run, sequential\n",
                  xa->bus.c_str());
      try {
        r = run_vcan_experiment(cfg, vo);
      } catch (const std::runtime_error& e) {
        throw UserError(std::string("experiment --bus ") + xa->bus + ": " + e.what());
      }
    }
    out->commit();
    std::printf("\n%s", study::results_table(r).c_str());
    std::printf("results: %s/results.json (plots: /usr/bin/python3 scripts/plot_study.py %s)\n",
                xa->out.c_str(), xa->out.c_str());
  });
}

}  // namespace ilcan::app
