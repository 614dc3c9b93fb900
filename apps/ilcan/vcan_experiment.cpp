// ilcan experiment --bus vcan0,vcan1,… — the study (study/experiment.hpp) with real processes on
// SocketCAN, for a Linux box with vcan (or real buses with the virtual robot on them):
//
//   per setting, per iteration k, in out/<setting>/iter_<k>/:
//     tables.csv     the tables of run k (k = 0: the initial tables of eq. 9–13)
//     candump/       `candump -l <buses>` runs here for the whole run
//     sim.out        `ilcan sim --bus … --seed S --mismatch X --noise-seed N --start q0
//                    --tracker tracker.csv`: the virtual robot, started before the controller
//     rt.out rt.log  `ilcan-rt --tables tables.csv --trace rt.log --bus …`: boot, play, stop
//     trace.log      candump's capture (moved out of candump/): what the learning reads
//     estimate.csv run.csv learn_state.yaml   as the sim study writes them
//   then the learn step of `ilcan learn` (study::analyse_run on trace.log, ilc::learn_step with
//   the study's options) writes iter_<k+1>/tables.csv; out/results.json has results_json's
//   schema, its TCP errors from the sim's tracker CSV.
//
// The runs are sequential (they share the buses), so --jobs does not apply. What differs from
// the lockstep study: real time, so the noise is not bit-for-bit repeatable and a run may end in
// a supervisor stop (a loaded machine: late feedback) — then the sequence of that setting ends
// there with the stop reason in results.json (as a stopped lockstep run); the joint truth of
// the lockstep (true_joint_rms_mrad, estimate_joint_rms_mrad) is null here: the sim exports only the tracker.
#include "vcan_experiment.hpp"

#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <numbers>
#include <sstream>
#include <stdexcept>
#include <thread>

#include "ilcan/control/tables.hpp"
#include "ilcan/io/atomic_file.hpp"
#include "ilcan/estimation/estimate_csv.hpp"
#include "ilcan/ilc/feedforward.hpp"
#include "ilcan/ilc/learn.hpp"
#include "ilcan/ilc/learn_state.hpp"
#include "ilcan/model/elastic_joint.hpp"
#include "ilcan/model/robot_model.hpp"
#include "ilcan/model/trajectory.hpp"
#include "ilcan/study/run_analysis.hpp"

namespace ilcan::app {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

//! True when every interface of a comma-separated list is a vcan.
bool all_vcan(const std::string& buses) {
  std::size_t at = 0;
  for (;;) {
    if (buses.compare(at, 4, "vcan") != 0) return false;
    at = buses.find(',', at);
    if (at == std::string::npos) return true;
    ++at;
  }
}

double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

void pause_s(double s) { std::this_thread::sleep_for(std::chrono::duration<double>(s)); }

std::string read_text(const fs::path& p) {
  std::ifstream f(p);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

//! The first line of text that starts with prefix (without it), or "".
std::string line_after(const std::string& text, const std::string& prefix) {
  std::istringstream s(text);
  for (std::string line; std::getline(s, line);)
    if (line.rfind(prefix, 0) == 0) return line.substr(prefix.size());
  return "";
}

std::string join(const std::vector<std::string>& v, const char* sep) {
  std::string o;
  for (std::size_t i = 0; i < v.size(); ++i) o += (i ? sep : "") + v[i];
  return o;
}

//! A child process with stdout and stderr in a file; killed (SIGKILL) if still running when
//! destroyed, so an exception leaves no process behind.
class Child {
 public:
  Child(std::vector<std::string> argv, const fs::path& cwd, const fs::path& out)
      : name_(argv.at(0)) {
    std::vector<char*> args;
    for (auto& a : argv) args.push_back(a.data());
    args.push_back(nullptr);
    const std::string cwd_s = cwd.string(), out_s = out.string();
    std::fflush(stdout);
    pid_ = ::fork();
    if (pid_ < 0) throw std::runtime_error("fork for " + name_ + ": " + std::strerror(errno));
    if (pid_ == 0) {
      const int fd = ::open(out_s.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      if (fd >= 0) {
        ::dup2(fd, 1);
        ::dup2(fd, 2);
        ::close(fd);
      }
      if (::chdir(cwd_s.c_str()) != 0) _exit(126);
      ::execvp(args[0], args.data());
      std::fprintf(stderr, "exec %s: %s\n", args[0], std::strerror(errno));
      _exit(127);
    }
  }
  Child(const Child&) = delete;
  Child& operator=(const Child&) = delete;
  ~Child() {
    if (running()) {
      ::kill(pid_, SIGKILL);
      ::waitpid(pid_, nullptr, 0);
    }
  }
  [[nodiscard]] bool running() {
    if (done_) return false;
    int st = 0;
    const pid_t r = ::waitpid(pid_, &st, WNOHANG);
    if (r == 0) return true;
    done_ = true;
    code_ = r < 0 ? -1 : WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
    return false;
  }
  //! Waits up to timeout_s; true when it ended (exit_code() then valid).
  bool wait_for(double timeout_s) {
    const auto t0 = Clock::now();
    while (running()) {
      if (seconds_since(t0) > timeout_s) return false;
      pause_s(0.02);
    }
    return true;
  }
  //! SIGINT, then SIGKILL if it is not gone within grace_s. Returns the exit code.
  int stop(double grace_s) {
    if (running()) ::kill(pid_, SIGINT);
    if (!wait_for(grace_s)) {
      ::kill(pid_, SIGKILL);
      wait_for(5.0);
    }
    return code_;
  }
  [[nodiscard]] int exit_code() const noexcept { return code_; }
  [[nodiscard]] const std::string& name() const noexcept { return name_; }

 private:
  std::string name_;
  pid_t pid_ = -1;
  bool done_ = false;
  int code_ = -1;
};

//! ilcan-rt: the given path, else beside this executable (installed) or in the build tree
//! (apps/ilcan/ilcan → apps/ilcan-rt/ilcan-rt), else from PATH.
std::string find_ilcan_rt(const std::string& given) {
  if (given.find('/') != std::string::npos) return fs::absolute(given).string();
  if (!given.empty()) return given;
  std::error_code ec;
  const fs::path self = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) {
    for (const fs::path& p : {self.parent_path() / "ilcan-rt",
                              self.parent_path().parent_path() / "ilcan-rt" / "ilcan-rt"})
      if (fs::is_regular_file(p, ec)) return p.string();
  }
  return "ilcan-rt";
}

std::string self_exe() {
  std::error_code ec;
  const fs::path self = fs::read_symlink("/proc/self/exe", ec);
  if (ec) throw std::runtime_error("cannot read /proc/self/exe: " + ec.message());
  return self.string();
}

//! What one run on the buses left behind.
struct BusRun {
  bool completed = false;  //!< ilcan-rt exited 0 and reported completion
  std::string failure;     //!< otherwise why
};

BusRun run_on_buses(const VcanExperimentOptions& o, const fs::path& it, std::uint64_t noise_seed,
                    const model::JointVector& q0) {
  const std::string buses = join(o.buses, ",");
  const fs::path cap = it / "candump";
  fs::remove_all(cap);
  fs::create_directories(cap);

  std::vector<std::string> dump{o.candump, "-l"};
  dump.insert(dump.end(), o.buses.begin(), o.buses.end());
  Child candump(dump, cap, it / "candump.out");

  std::string start;
  char buf[32];
  for (int j = 0; j < model::kJoints; ++j) {
    std::snprintf(buf, sizeof buf, "%s%.12g", j ? "," : "", q0(j) * 180.0 / std::numbers::pi);
    start += buf;
  }
  std::vector<std::string> sim_argv{self_exe(), "sim", "--config", o.config_path, "--bus", buses,
                                    "--seed", std::to_string(o.study.seed), "--mismatch",
                                    std::to_string(o.study.mismatch), "--realism",
                                    sim::to_string(o.study.realism), "--noise-seed",
                                    std::to_string(noise_seed), "--start", start, "--tracker",
                                    (it / "tracker.csv").string()};
  if (!o.study.realism_off.empty()) {
    std::string off;
    for (const std::string& e : o.study.realism_off) off += (off.empty() ? "" : ",") + e;
    sim_argv.insert(sim_argv.end(), {"--realism-off", off});
  }
  sim_argv.insert(sim_argv.end(), o.sim_args.begin(), o.sim_args.end());
  Child sim(sim_argv, it, it / "sim.out");
  const auto t0 = Clock::now();
  while (read_text(it / "sim.out").find("sim: running") == std::string::npos) {
    if (!sim.running())
      throw std::runtime_error("ilcan sim exited (" + std::to_string(sim.exit_code()) +
                               ") before running: " + read_text(it / "sim.out"));
    if (!candump.running())
      throw std::runtime_error("candump exited (" + std::to_string(candump.exit_code()) +
                               "): " + read_text(it / "candump.out"));
    if (seconds_since(t0) > 60) throw std::runtime_error("ilcan sim did not start within 60 s");
    pause_s(0.05);
  }
  pause_s(1.0);  // candump has no ready signal; the controller's first frame must be captured
  if (!candump.running())
    throw std::runtime_error("candump exited (" + std::to_string(candump.exit_code()) +
                             "): " + read_text(it / "candump.out"));

  std::vector<std::string> rt_argv{find_ilcan_rt(o.ilcan_rt), "--config", o.config_path,
                                   "--tables", (it / "tables.csv").string(), "--trace",
                                   (it / "rt.log").string(), "--bus", buses};
  // The robot is `ilcan sim`: on vcan buses ilcan-rt is told so (its slow-motion and
  // supervision knobs need it); on real buses it gets the full supervision.
  if (all_vcan(buses)) rt_argv.emplace_back("--simulation");
  if (o.time_scale != 1) {
    rt_argv.emplace_back("--time-scale");
    rt_argv.push_back(std::to_string(o.time_scale));
  }
  rt_argv.insert(rt_argv.end(), o.rt_args.begin(), o.rt_args.end());
  Child rt(rt_argv, it, it / "rt.out");
  BusRun out;
  if (!rt.wait_for(o.run_timeout_s)) {
    rt.stop(30.0);  // SIGINT: a controlled halt
    out.failure = "ilcan-rt did not finish within " + std::to_string(o.run_timeout_s) + " s";
  }
  const int rc = rt.exit_code();
  pause_s(0.5);  // the last answers reach candump
  const int sim_rc = sim.stop(30.0);
  candump.stop(10.0);

  const std::string rt_out = read_text(it / "rt.out");
  if (out.failure.empty()) {
    if (rc == 0 && rt_out.find("report: completed") != std::string::npos) {
      out.completed = true;
    } else {
      const std::string why = line_after(rt_out, "report: STOPPED: ");
      out.failure = "run stopped: " +
                    (why.empty() ? "ilcan-rt exited " + std::to_string(rc) + ": " +
                                       rt_out.substr(rt_out.size() > 300 ? rt_out.size() - 300 : 0)
                                 : why);
    }
  }
  if (sim_rc != 0 && out.completed) {
    out.completed = false;
    out.failure = "ilcan sim exited " + std::to_string(sim_rc);
  }
  // candump -l names its file candump-<date>.log: it becomes trace.log.
  for (const auto& e : fs::directory_iterator(cap)) {
    if (e.is_regular_file() && e.path().filename().string().rfind("candump-", 0) == 0) {
      fs::rename(e.path(), it / "trace.log");
      break;
    }
  }
  if (!fs::exists(it / "trace.log") && out.failure.empty()) {
    out.completed = false;
    out.failure = "candump wrote no capture";
  }
  return out;
}

//! One setting's sequence of runs (run_setting of experiment.cpp with processes for the run).
study::SettingSummary run_setting(const config::RobotConfig& cfg, const model::RobotModel& robot,
                                  const model::JointTrajectory& traj, ilc::Setting setting,
                                  const VcanExperimentOptions& vo) {
  const study::ExperimentOptions& o = vo.study;
  study::SettingSummary out;
  out.setting = setting;
  const fs::path dir = fs::absolute(o.out_dir) / study::setting_dir(setting);
  fs::create_directories(dir);
  control::Tables tables = ilc::initial_tables(cfg, robot, traj);
  ilc::LearnState state = ilc::initial_learn_state(setting);
  const ilc::LearnOptions lo = study::learn_options(cfg, robot, traj, setting, o);
  const model::JointVector q0 = traj.derivative[0].col(0);
  for (int k = 0; k <= o.iterations; ++k) {
    const auto t0 = Clock::now();
    study::RunSummary rs;
    rs.iteration = k;
    rs.true_rms_rad.fill(std::numeric_limits<double>::quiet_NaN());  // no joint truth: null
    rs.estimate_rms_rad.fill(std::numeric_limits<double>::quiet_NaN());
    const fs::path it = dir / ("iter_" + std::to_string(k));
    fs::create_directories(it);
    control::write_tables((it / "tables.csv").string(), tables);
    const std::uint64_t noise_seed = study::run_noise_seed(o.seed, k);
    const BusRun br = run_on_buses(vo, it, noise_seed, q0);
    if (!br.completed) {
      rs.failure = br.failure;
    } else {
      try {
        study::AnalysisOptions ao;  // what `ilcan learn --bus …` does with the trace
        ao.bus_interfaces = vo.buses;
        ao.time_scale = vo.time_scale;
        ao.estimator.imu_known_delay_s = study::imu_delay_of(o);
        const study::RunAnalysis ra = study::analyse_run(cfg, robot, traj, tables,
                                                         (it / "trace.log").string(),
                                                         (it / "tracker.csv").string(), ao);
        study::record_and_learn(cfg, robot, traj, setting, lo, ra, k, o.iterations, it, tables,
                                state, rs);
      } catch (const std::system_error&) {
        throw;  // an output that could not be written (disk full) fails the study, not the run
      } catch (const std::exception& e) {
        rs.ok = rs.tcp_rms_mm > 0;
        rs.failure = std::string("learn step refused: ") + e.what();
      }
    }
    rs.wall_s = seconds_since(t0);
    out.runs.push_back(rs);
    if (o.progress) {
      char line[256];
      std::snprintf(line, sizeof line,
                    "%-20s iter %2d  TCP rms %7.3f mm  max %7.3f mm  IMU %6.3f m/s^2  (%.1f s)%s",
                    std::string(ilc::to_string(setting)).c_str(), k, rs.tcp_rms_mm, rs.tcp_max_mm,
                    rs.imu_rms_mps2, rs.wall_s, rs.failure.empty() ? "" : "  !");
      o.progress(line + (rs.failure.empty() ? std::string() : "  " + rs.failure));
    }
    if (!rs.failure.empty()) break;  // the sequence cannot go on without a good run
  }
  return out;
}

}  // namespace

study::ExperimentResult run_vcan_experiment(const config::RobotConfig& cfg,
                                            const VcanExperimentOptions& o) {
  const auto t0 = Clock::now();
  if (o.buses.size() != cfg.buses.size())
    throw std::runtime_error("--bus names " + std::to_string(o.buses.size()) +
                             " interface(s), the configuration has " +
                             std::to_string(cfg.buses.size()) + " bus(es)");
  for (const auto& b : o.buses)
    if (!fs::exists(fs::path("/sys/class/net") / b))
      throw std::runtime_error("--bus: no network interface '" + b +
                               "' here (create it: ip link add dev " + b +
                               " type vcan && ip link set up " + b +
                               "; or run through scripts/vcan-vm.sh)");
  const model::RobotModel robot = model::RobotModel::from_config(cfg);
  const model::JointTrajectory traj = model::make_trajectory(
      robot, o.study.trajectory, static_cast<double>(cfg.control_period_us) * 1e-6);
  std::vector<ilc::Setting> settings = o.study.settings;
  if (settings.empty())
    settings = {ilc::Setting::kRefIlcLoad, ilc::Setting::kTrqIlcLoad, ilc::Setting::kHybridLoad,
                ilc::Setting::kHybridMotor};
  fs::create_directories(o.study.out_dir);
  study::ExperimentResult r;
  r.seed = o.study.seed;
  r.mismatch = o.study.mismatch;
  r.realism = o.study.realism;
  r.realism_off = o.study.realism_off;
  r.imu_delay_s = study::imu_delay_of(o.study);
  r.iterations = o.study.iterations;
  for (const ilc::Setting s : settings) r.settings.push_back(run_setting(cfg, robot, traj, s, o));
  if (!r.settings.empty() && !r.settings[0].runs.empty()) {
    r.kkf_em_tcp_rms_mm = r.settings[0].runs[0].kkf_tcp_rms_mm;
    r.motor_tcp_rms_mm = r.settings[0].runs[0].motor_tcp_rms_mm;
  }
  r.wall_s = seconds_since(t0);
  io::write_file_atomically((fs::path(o.study.out_dir) / "results.json").string(),
                                 study::results_json(r));
  return r;
}

}  // namespace ilcan::app
