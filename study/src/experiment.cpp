// The study (experiment.hpp).
#include "ilcan/study/experiment.hpp"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <mutex>
#include <sstream>
#include <stdexcept>
#include <system_error>
#include <thread>

#include "ilcan/io/atomic_file.hpp"
#include "ilcan/estimation/estimate_csv.hpp"
#include "ilcan/estimation/estimator_report.hpp"
#include "ilcan/estimation/trace_samples.hpp"
#include "ilcan/identification/apply.hpp"
#include "ilcan/identification/identify.hpp"
#include "ilcan/ilc/feedforward.hpp"
#include "ilcan/ilc/learn.hpp"
#include "ilcan/ilc/learn_state.hpp"
#include "ilcan/model/elastic_joint.hpp"
#include "ilcan/model/robot_model.hpp"
#include "ilcan/model/trajectory.hpp"
#include "ilcan/study/kinematic_floor.hpp"
#include "ilcan/study/lockstep.hpp"
#include "ilcan/study/run_analysis.hpp"

namespace ilcan::study {

namespace fs = std::filesystem;

std::string setting_dir(ilc::Setting s) {
  std::string n(ilc::to_string(s));
  for (char& c : n)
    if (c == '(' || c == ')') c = '_';
  return n;
}

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

std::string json_number(double v) {
  if (!std::isfinite(v)) return "null";
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

std::string json_string(const std::string& s) {
  std::string o = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') {
      o += '\\';
      o += c;
    } else if (static_cast<unsigned char>(c) < 0x20) {
      o += ' ';
    } else {
      o += c;
    }
  }
  return o + "\"";
}

}  // namespace

std::uint64_t run_noise_seed(std::uint64_t seed, int k) {
  return seed * std::uint64_t{1000003} + static_cast<std::uint64_t>(k);
}

void record_and_learn(const config::RobotConfig& cfg, const model::RobotModel& robot,
                      const model::JointTrajectory& traj, ilc::Setting setting,
                      const ilc::LearnOptions& lo, const RunAnalysis& ra, int k, int iterations,
                      const fs::path& dir, control::Tables& tables, ilc::LearnState& state,
                      RunSummary& rs) {
  estimation::write_estimate_csv((dir / "estimate.csv").string(), ra.estimate);
  write_run_csv((dir / "run.csv").string(), traj, robot, ra);
  rs.ok = true;
  rs.tcp_rms_mm = ra.errors.tcp_rms_mm;
  rs.tcp_max_mm = ra.errors.tcp_max_mm;
  rs.imu_rms_mps2 = ra.errors.imu_rms_mps2;
  rs.kkf_tcp_rms_mm = ra.errors.kkf_tcp_rms_mm;
  rs.motor_tcp_rms_mm = ra.errors.motor_tcp_rms_mm;
  rs.estimator_json =
      estimation::estimator_report_json(ra.estimate, estimation::EstimatorOptions{}, false);
  if (k >= iterations) return;
  ilc::LearnResult lr = ilc::learn_step(cfg, robot, traj, tables, state, setting, ra.measured, lo);
  double gu = 0, gr = 0;
  for (const auto& j : lr.report.joints) {
    gu += j.gains.gamma_u;
    gr += j.gains.gamma_r;
  }
  rs.gamma_u = gu / model::kJoints;
  rs.gamma_r = gr / model::kJoints;
  tables = std::move(lr.tables);
  state = lr.state;
  ilc::write_learn_state((dir / "learn_state.yaml").string(), state);
}

ilc::LearnOptions learn_options(const config::RobotConfig& cfg, const model::RobotModel& robot,
                                const model::JointTrajectory& traj, ilc::Setting setting,
                                const ExperimentOptions& o,
                                std::array<ilc::QChoice, model::kJoints>* choice) {
  ilc::LearnOptions lo;
  lo.divergence_guard = o.divergence_guard;
  lo.clamp_feedforward = true;  // the drive saturates anyway; the study records how often
  lo.q_order = o.q_order;
  lo.update = o.update;
  lo.gain_norm = o.gain_norm;
  lo.trust = o.trust;
  const auto nominal = model::elastic_joints(cfg);
  if (o.auto_q) {
    const auto c = ilc::choose_q(cfg, nominal, ilc::learns_load_side(setting),
                                 ilc::load_inertia_range(robot, traj, lo.inertia_stride),
                                 traj.period_s, o.uncertainty, o.auto_q_orders);
    for (std::size_t j = 0; j < nominal.size(); ++j) {
      lo.q_cutoff_hz[j] = c[j].cutoff_hz;
      lo.q_orders[j] = c[j].order;
    }
    if (choice) *choice = c;
    return lo;
  }
  for (std::size_t j = 0; j < nominal.size(); ++j)
    lo.q_cutoff_hz[j] = o.q_cutoff_scale[j] * nominal[j].anti_resonance_hz();
  return lo;
}

namespace {

//! The truth row of table sample j: trace sample i = first + j is tracker/truth row i − 1.
const TruthSample& truth_at(const std::vector<TruthSample>& truth, std::size_t first,
                            std::size_t j) {
  const std::size_t i = first + j;
  if (i == 0 || i - 1 >= truth.size())
    throw std::runtime_error("ground truth: no row for trace sample " + std::to_string(i) +
                             " (" + std::to_string(truth.size()) + " rows)");
  return truth[i - 1];
}

}  // namespace

double imu_delay_of(const ExperimentOptions& o) {
  return o.imu_delay_s.value_or(
      sim::imu_configured_delay_s(sim::realism_preset(o.realism, o.realism_off).imu));
}

namespace {

void joint_truth(const model::JointTrajectory& traj, const RunAnalysis& ra,
                 const std::vector<TruthSample>& truth, const model::RobotModel& nominal,
                 const model::RobotModel& true_robot, RunSummary& rs) {
  const std::size_t M = traj.samples();
  std::array<double, model::kJoints> e{}, est{};
  model::JointSeries q_true(model::kJoints, static_cast<Eigen::Index>(M));
  for (std::size_t j = 0; j < M; ++j) {
    const TruthSample& t = truth_at(truth, ra.samples.first_sample, j);
    const auto c = static_cast<Eigen::Index>(j);
    q_true.col(c) = t.q_l;
    for (int i = 0; i < model::kJoints; ++i) {
      const auto u = static_cast<std::size_t>(i);
      e[u] += std::pow(traj.q()(i, c) - t.q_l(i), 2);
      est[u] += std::pow(ra.estimate.q_l(i, c) - t.q_l(i), 2);
    }
  }
  for (std::size_t i = 0; i < e.size(); ++i) {
    rs.true_rms_rad[i] = std::sqrt(e[i] / static_cast<double>(M));
    rs.estimate_rms_rad[i] = std::sqrt(est[i] / static_cast<double>(M));
  }
  // The kinematic floor (kinematic_floor.hpp): reporting only.
  rs.tcp_kinematic_floor_mm = kinematic_floor_rms_mm(nominal, true_robot, traj.q());
  rs.estimate_kinematic_floor_mm = kinematic_floor_rms_mm(nominal, true_robot, q_true);
  if (ra.errors.have_tracker) {
    rs.tcp_rms_true_kinematics_mm = tcp_rms_through_mm(true_robot, traj.q(), ra.p_tracker);
    rs.kkf_tcp_rms_true_kinematics_mm = tcp_rms_through_mm(true_robot, ra.estimate.q_l, ra.p_tracker);
    rs.motor_tcp_rms_true_kinematics_mm =
        tcp_rms_through_mm(true_robot, ra.estimate.q_l_rough, ra.p_tracker);
  }
}

//! joints.csv: per table sample the desired, the true and the estimated load angles [rad].
void write_joints_csv(const std::string& path, const model::JointTrajectory& traj,
                      const RunAnalysis& ra, const std::vector<TruthSample>& truth) {
  std::string b = "t_s";
  for (const char* what : {"q_ld", "q_l_true", "q_l_est"})
    for (int i = 1; i <= model::kJoints; ++i) b += "," + std::string(what) + "_" + std::to_string(i);
  b += "\n";
  char buf[32];
  auto put = [&](double v) {
    const int n = std::snprintf(buf, sizeof buf, ",%.9g", v);
    b.append(buf, static_cast<std::size_t>(n));
  };
  for (std::size_t j = 0; j < traj.samples(); ++j) {
    const TruthSample& t = truth_at(truth, ra.samples.first_sample, j);
    const auto c = static_cast<Eigen::Index>(j);
    b += std::to_string(static_cast<double>(j) * traj.period_s);
    for (int i = 0; i < model::kJoints; ++i) put(traj.q()(i, c));
    for (int i = 0; i < model::kJoints; ++i) put(t.q_l(i));
    for (int i = 0; i < model::kJoints; ++i) put(ra.estimate.q_l(i, c));
    b += "\n";
  }
  io::write_file_atomically(path, b);
}

//! One setting's sequence of runs.
//! The model the learning uses: the configuration's, or an identified one (ExperimentOptions::
//! identify). `plant` stays the configuration the virtual robot is drawn from.
struct LearningModel {
  const config::RobotConfig* plant = nullptr;
  config::RobotConfig cfg;
  std::string urdf_xml;  //!< "" = the configuration's URDF
  [[nodiscard]] model::RobotModel robot() const {
    if (urdf_xml.empty()) return model::RobotModel::from_config(cfg);
    identification::IdentifiedModel m;
    m.cfg = cfg;
    m.urdf_xml = urdf_xml;
    return m.robot();
  }
};

SettingSummary run_setting(const LearningModel& lm, const model::JointTrajectory& traj,
                           ilc::Setting setting, const ExperimentOptions& o,
                           const std::function<void(const std::string&)>& progress) {
  const config::RobotConfig& cfg = lm.cfg;
  // A model of this thread's own: a RobotModel and its copies share one KDL chain, whose joints
  // cache their last pose in mutable members (KDL::Joint), so one model used by two threads
  // races (seen: different results.json for the same seed with --jobs 2).
  const model::RobotModel robot = lm.robot();
  // The true robot's kinematics, for the kinematic floor (reporting only; its own instance per
  // thread, as above).
  const model::RobotModel true_robot = sim::true_model(
      *lm.plant, o.seed, o.mismatch, sim::realism_preset(o.realism, o.realism_off));
  SettingSummary out;
  out.setting = setting;
  const fs::path dir = fs::path(o.out_dir) / setting_dir(setting);
  fs::create_directories(dir);
  // Iteration 0 (eq. 9–13), its feedforward saturated at the torque limits as the drive would
  // (an identified payload can ask for more than a wrist motor has); the configuration's own
  // model never does on the shipped robot, so without --identify this is initial_tables().
  const ilc::InitialUpdates x0 = ilc::initial_updates(cfg, robot, traj);
  std::size_t clamped0 = 0;
  control::Tables tables = ilc::make_tables(cfg, model::elastic_joints(cfg), traj, x0.r_q,
                                            x0.tau_nl, 0, &clamped0);
  if (clamped0 > 0 && progress)
    progress(std::string(ilc::to_string(setting)) + ": " + std::to_string(clamped0) +
             " joint samples of the initial feedforward saturated at the torque limit");
  ilc::LearnState state = ilc::initial_learn_state(setting);
  std::array<ilc::QChoice, model::kJoints> choice{};
  const ilc::LearnOptions lo = learn_options(cfg, robot, traj, setting, o, &choice);
  if (o.auto_q && progress) {
    std::string text = std::string(ilc::to_string(setting)) + ": Q chosen per joint\n" +
                       ilc::describe(choice, cfg);
    text.pop_back();
    progress(text);
  }
  for (int k = 0; k <= o.iterations; ++k) {
    const auto t0 = std::chrono::steady_clock::now();
    RunSummary rs;
    rs.iteration = k;
    const fs::path it = dir / ("iter_" + std::to_string(k));
    fs::create_directories(it);
    control::write_tables((it / "tables.csv").string(), tables);
    LockstepOptions lso;
    lso.physics.seed = o.seed;
    lso.physics.mismatch_scale = o.mismatch;
    lso.physics.realism = o.realism;
    lso.physics.realism_off = o.realism_off;
    lso.physics.noise_seed = run_noise_seed(o.seed, k);
    lso.physics.initial_q_l = traj.derivative[0].col(0);
    lso.trace_path = (it / "trace.log").string();
    lso.tracker_path = (it / "tracker.csv").string();
    lso.record_truth = true;
    const LockstepResult lr = run_lockstep(*lm.plant, tables, lso);
    if (!lr.completed) {
      rs.failure = "run stopped: " + lr.stop_text;
    } else {
      try {
        AnalysisOptions ao;
        ao.settle_cycles = lso.controller.settle_cycles;
        ao.estimator.imu_known_delay_s = imu_delay_of(o);
        ao.play_start = static_cast<std::size_t>(lr.play_start_cycle);
        const RunAnalysis ra =
            analyse_run(cfg, robot, traj, tables, lso.trace_path, lso.tracker_path, ao);
        joint_truth(traj, ra, lr.truth, robot, true_robot, rs);
        write_joints_csv((it / "joints.csv").string(), traj, ra, lr.truth);
        record_and_learn(cfg, robot, traj, setting, lo, ra, k, o.iterations, it, tables, state, rs);
      } catch (const std::system_error&) {
        throw;  // an output that could not be written (disk full) fails the study, not the run
      } catch (const std::exception& e) {
        rs.ok = rs.tcp_rms_mm > 0;
        rs.failure = std::string("learn step refused: ") + e.what();
      }
    }
    rs.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    out.runs.push_back(rs);
    if (progress) {
      char line[256];
      std::snprintf(line, sizeof line, "%-20s iter %2d  TCP rms %7.3f mm  max %7.3f mm  IMU %6.3f m/s^2  (%.1f s)%s",
                    std::string(ilc::to_string(setting)).c_str(), k, rs.tcp_rms_mm, rs.tcp_max_mm,
                    rs.imu_rms_mps2, rs.wall_s, rs.failure.empty() ? "" : "  !");
      progress(line + (rs.failure.empty() ? std::string() : "  " + rs.failure));
    }
    if (!rs.failure.empty()) break;  // the sequence cannot go on without a good run
  }
  return out;
}

}  // namespace

ExperimentResult run_experiment(const config::RobotConfig& cfg_in, const ExperimentOptions& o) {
  // `paper`: the nominal model of the study before issue 17 had no tool (none was configured).
  const bool strip_tool = sim::realism_preset(o.realism).tool.study_without_config_tool && cfg_in.tool;
  config::RobotConfig cfg_copy;
  if (strip_tool) {
    cfg_copy = cfg_in;
    cfg_copy.tool.reset();
  }
  const config::RobotConfig& cfg = strip_tool ? cfg_copy : cfg_in;
  const auto t0 = std::chrono::steady_clock::now();
  const model::RobotModel robot = model::RobotModel::from_config(cfg);
  const model::JointTrajectory traj = model::make_trajectory(
      robot, o.trajectory, static_cast<double>(cfg.control_period_us) * 1e-6);
  std::vector<ilc::Setting> settings = o.settings;
  if (settings.empty())
    settings = {ilc::Setting::kRefIlcLoad, ilc::Setting::kTrqIlcLoad, ilc::Setting::kHybridLoad,
                ilc::Setting::kHybridMotor};
  fs::create_directories(o.out_dir);

  ExperimentResult r;
  r.seed = o.seed;
  r.mismatch = o.mismatch;
  r.realism = o.realism;
  r.realism_off = o.realism_off;
  r.imu_delay_s = imu_delay_of(o);
  r.iterations = o.iterations;
  r.settings.resize(settings.size());
  LearningModel lm{&cfg, cfg, ""};
  if (o.identify) {
    // The identification run: the configuration's initial tables, a noise draw of its own.
    const fs::path dir = fs::path(o.out_dir) / "identification";
    fs::create_directories(dir);
    const control::Tables tables = ilc::initial_tables(cfg, robot, traj);
    LockstepOptions lso;
    lso.physics.seed = o.seed;
    lso.physics.mismatch_scale = o.mismatch;
    lso.physics.realism = o.realism;
    lso.physics.realism_off = o.realism_off;
    lso.physics.noise_seed = run_noise_seed(o.seed, 999);
    lso.physics.initial_q_l = traj.derivative[0].col(0);
    lso.trace_path = (dir / "trace.log").string();
    lso.tracker_path = (dir / "tracker.csv").string();
    const LockstepResult run = run_lockstep(cfg, tables, lso);
    if (!run.completed)
      throw std::runtime_error("experiment: the identification run stopped: " + run.stop_text);
    AnalysisOptions ao;
    ao.settle_cycles = lso.controller.settle_cycles;
    ao.estimator.imu_known_delay_s = imu_delay_of(o);
    ao.play_start = static_cast<std::size_t>(run.play_start_cycle);
    const RunAnalysis ra =
        analyse_run(cfg, robot, traj, tables, lso.trace_path, lso.tracker_path, ao);
    r.identification_tcp_rms_mm = ra.errors.tcp_rms_mm;
    const identification::Identification id = identification::identify(
        cfg, robot, estimation::read_trace(cfg, lso.trace_path));
    const identification::IdentifiedModel im =
        identification::apply_identification(cfg, id, traj.derivative[0].col(0));
    std::string text = identification::describe(id, cfg);
    for (const auto& n : im.notes) text += "applied: " + n + "\n";
    io::write_file_atomically((dir / "identification.txt").string(), text);
    io::write_file_atomically((dir / "identified.yaml").string(),
                                   identification::variant_yaml(id, cfg, cfg.source));
    lm.cfg = im.cfg;
    lm.urdf_xml = im.urdf_xml;
    r.identified = true;
    r.identified_payload_kg = id.tool_mass_kg;
    r.identified_payload_sigma_kg = id.tool[0].sigma;
    if (o.progress) {
      char line[200];
      std::snprintf(line, sizeof line,
                    "identification run: TCP rms %.3f mm; tool %.2f +- %.2f kg (95 %%); the "
                    "settings learn on the identified model",
                    r.identification_tcp_rms_mm, id.tool_mass_kg, 1.96 * id.tool[0].sigma);
      o.progress(line);
    }
  }
  std::mutex mu;
  const auto progress = [&](const std::string& line) {
    const std::lock_guard<std::mutex> lock(mu);
    if (o.progress) o.progress(line);
  };
  std::vector<std::string> errors(settings.size());
  std::size_t next = 0;
  const auto worker = [&] {
    for (;;) {
      std::size_t i;
      {
        const std::lock_guard<std::mutex> lock(mu);
        if (next >= settings.size()) return;
        i = next++;
      }
      try {
        r.settings[i] = run_setting(lm, traj, settings[i], o, progress);
      } catch (const std::exception& e) {
        errors[i] = std::string(ilc::to_string(settings[i])) + ": " + e.what();
      }
    }
  };
  const int jobs = std::max(1, std::min<int>(o.jobs, static_cast<int>(settings.size())));
  std::vector<std::thread> pool;
  for (int j = 1; j < jobs; ++j) pool.emplace_back(worker);
  worker();
  for (auto& t : pool) t.join();
  for (const auto& e : errors)
    if (!e.empty()) throw std::runtime_error("experiment: " + e);
  if (!r.settings.empty() && !r.settings[0].runs.empty()) {
    r.kkf_em_tcp_rms_mm = r.settings[0].runs[0].kkf_tcp_rms_mm;
    r.motor_tcp_rms_mm = r.settings[0].runs[0].motor_tcp_rms_mm;
    r.estimate_kinematic_floor_mm = r.settings[0].runs[0].estimate_kinematic_floor_mm;
    r.kkf_em_tcp_rms_true_kinematics_mm = r.settings[0].runs[0].kkf_tcp_rms_true_kinematics_mm;
    r.motor_tcp_rms_true_kinematics_mm = r.settings[0].runs[0].motor_tcp_rms_true_kinematics_mm;
    r.estimator_json = r.settings[0].runs[0].estimator_json;
  }
  r.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  io::write_file_atomically((fs::path(o.out_dir) / "results.json").string(), results_json(r));
  return r;
}

namespace {
std::string json_mrad(bool ok, const std::array<double, model::kJoints>& v) {
  std::string out = "[";
  for (std::size_t i = 0; i < v.size(); ++i)
    out += (i ? ", " : "") + json_number(ok ? 1e3 * v[i] : kNaN);
  return out + "]";
}
}  // namespace

std::string results_json(const ExperimentResult& r) {
  std::ostringstream s;
  s << "{\n  \"seed\": " << r.seed << ",\n  \"mismatch\": " << json_number(r.mismatch)
    << ",\n  \"realism\": \"" << sim::to_string(r.realism) << "\""
    << ",\n  \"realism_off\": [";
  for (std::size_t i = 0; i < r.realism_off.size(); ++i)
    s << (i ? ", " : "") << json_string(r.realism_off[i]);
  s << "], \"imu_known_delay_ms\": " << json_number(1e3 * r.imu_delay_s)
    << ",\n  \"iterations\": " << r.iterations << ",\n  \"settings\": [";
  for (std::size_t i = 0; i < r.settings.size(); ++i) {
    const SettingSummary& st = r.settings[i];
    s << (i ? "," : "") << "\n    {\"name\": " << json_string(std::string(ilc::to_string(st.setting)))
      << ", \"dir\": " << json_string(setting_dir(st.setting)) << ", \"runs\": [";
    for (std::size_t k = 0; k < st.runs.size(); ++k) {
      const RunSummary& rs = st.runs[k];
      s << (k ? "," : "") << "\n      {\"iteration\": " << rs.iteration
        << ", \"ok\": " << (rs.ok ? "true" : "false")
        << ", \"tcp_rms_mm\": " << json_number(rs.ok ? rs.tcp_rms_mm : kNaN)
        << ", \"tcp_max_mm\": " << json_number(rs.ok ? rs.tcp_max_mm : kNaN)
        << ", \"imu_rms_mps2\": " << json_number(rs.ok ? rs.imu_rms_mps2 : kNaN)
        << ", \"kkf_tcp_rms_mm\": " << json_number(rs.ok ? rs.kkf_tcp_rms_mm : kNaN)
        << ", \"motor_tcp_rms_mm\": " << json_number(rs.ok ? rs.motor_tcp_rms_mm : kNaN)
        << ", \"tcp_kinematic_floor_mm\": " << json_number(rs.ok ? rs.tcp_kinematic_floor_mm : kNaN)
        << ", \"tcp_rms_true_kinematics_mm\": " << json_number(rs.ok ? rs.tcp_rms_true_kinematics_mm : kNaN)
        << ", \"estimate_kinematic_floor_mm\": " << json_number(rs.ok ? rs.estimate_kinematic_floor_mm : kNaN)
        << ", \"kkf_tcp_rms_true_kinematics_mm\": " << json_number(rs.ok ? rs.kkf_tcp_rms_true_kinematics_mm : kNaN)
        << ", \"motor_tcp_rms_true_kinematics_mm\": " << json_number(rs.ok ? rs.motor_tcp_rms_true_kinematics_mm : kNaN)
        << ", \"true_joint_rms_mrad\": " << json_mrad(rs.ok, rs.true_rms_rad)
        << ", \"estimate_joint_rms_mrad\": " << json_mrad(rs.ok, rs.estimate_rms_rad)
        << ", \"gamma_u\": " << json_number(rs.gamma_u)
        << ", \"gamma_r\": " << json_number(rs.gamma_r)
        << ", \"failure\": " << (rs.failure.empty() ? "null" : json_string(rs.failure)) << "}";
    }
    s << "\n    ]}";
  }
  s << "\n  ],\n  \"identification\": ";
  if (r.identified)
    s << "{\"run_tcp_rms_mm\": " << json_number(r.identification_tcp_rms_mm)
      << ", \"tool_mass_kg\": " << json_number(r.identified_payload_kg)
      << ", \"tool_mass_sigma_kg\": " << json_number(r.identified_payload_sigma_kg) << "}";
  else
    s << "null";
  s << ",\n  \"estimation\": {\"kkf_em_tcp_rms_mm\": " << json_number(r.kkf_em_tcp_rms_mm)
    << ", \"motor_tcp_rms_mm\": " << json_number(r.motor_tcp_rms_mm)
    << ", \"estimate_kinematic_floor_mm\": " << json_number(r.estimate_kinematic_floor_mm)
    << ", \"kkf_em_tcp_rms_true_kinematics_mm\": " << json_number(r.kkf_em_tcp_rms_true_kinematics_mm)
    << ", \"motor_tcp_rms_true_kinematics_mm\": " << json_number(r.motor_tcp_rms_true_kinematics_mm);
  if (!r.estimator_json.empty()) s << ",\n    \"estimator\": " << r.estimator_json;
  s << "}\n}\n";
  return s.str();
}

std::string results_table(const ExperimentResult& r) {
  std::ostringstream s;
  char buf[200];
  for (const SettingSummary& st : r.settings) {
    s << std::string(ilc::to_string(st.setting)) << "\n";
    s << "  iter   TCP rms [mm]   TCP max [mm]   IMU rms [m/s^2]\n";
    for (const RunSummary& rs : st.runs) {
      if (rs.ok) {
        std::snprintf(buf, sizeof buf, "  %4d   %12.3f   %12.3f   %15.3f%s\n", rs.iteration,
                      rs.tcp_rms_mm, rs.tcp_max_mm, rs.imu_rms_mps2,
                      rs.failure.empty() ? "" : "   (last: learning stopped)");
      } else {
        std::snprintf(buf, sizeof buf, "  %4d   failed: %s\n", rs.iteration, rs.failure.c_str());
      }
      s << buf;
    }
  }
  std::snprintf(buf, sizeof buf,
                "estimation (iteration 0): KKF-EM TCP rms %.3f mm, motor encoders only %.3f mm\n",
                r.kkf_em_tcp_rms_mm, r.motor_tcp_rms_mm);
  s << buf;
  if (r.estimate_kinematic_floor_mm > 0) {
    std::snprintf(buf, sizeof buf,
                  "  of which the robot's kinematic error (nominal vs true kinematics at the true "
                  "joints) %.3f mm;\n  through the true kinematics: KKF-EM %.3f mm, motor only "
                  "%.3f mm\n",
                  r.estimate_kinematic_floor_mm, r.kkf_em_tcp_rms_true_kinematics_mm,
                  r.motor_tcp_rms_true_kinematics_mm);
    s << buf;
  }
  std::snprintf(buf, sizeof buf, "wall time %.1f s\n", r.wall_s);
  s << buf;
  return s.str();
}

}  // namespace ilcan::study
