// ilcan-rt — the deployment binary: plays one tables file on the robot over SocketCAN and
// records the trace the offline tool learns from. Links drivers, rt, control and config only
// (no model, no simulator, no Eigen), per ARCHITECTURE.md.
//
// Lifecycle (ARCHITECTURE.md "Lifecycle of ilcan-rt"):
//   configure   robot configuration + tables (load_tables validates them against it), bus
//               budget, the controller built once on a null bus so that every check the
//               constructor makes runs before anything is opened; the plan is printed.
//               --dry-run ends here. Any problem: message, exit 2, nothing sent.
//   activate    SocketCAN on the (mapped) interfaces with own messages echoed back, so the
//               trace holds both directions in bus order; the trace writer thread; CiA 402
//               boot over SDO on the wall clock; then the real-time setup of this thread
//               (lock memory, prefault stack, SCHED_FIFO, CPU affinity: ok or warning each).
//               The setup comes after every allocation and after the helper threads started,
//               so that a finite RLIMIT_MEMLOCK cannot make a later allocation fail
//               (MCL_FUTURE) and the writer thread neither inherits SCHED_FIFO nor the CPU.
//               A failed real-time setup refuses the run (NMT stop, exit 1) unless
//               --allow-non-rt or --simulation; flush-to-zero is set and /dev/cpu_dma_latency
//               held at 0 for the run.
//   cyclic      rt::Runner, the one loop (also the lockstep's): PeriodicTimer on
//               CLOCK_MONOTONIC (absolute sleeps, overruns skipped) → Controller::cycle(woke,
//               periods) → telemetry → the overrun rules → trace observer. The controller
//               sends the master heartbeat every device consumes: if this process dies, the
//               drives stop themselves (docs/deployment.md, the fault table). SIGINT, SIGTERM,
//               SIGHUP, SIGQUIT request a controlled halt, a second one an immediate stop;
//               SIGPIPE is ignored.
//   report      telemetry, bus counters, trace counts, the stop reason.
//
// Exit codes: 0 the table played to its end and the robot shut down normally, trace complete;
// 1 the run stopped for another reason (operator, supervisor, boot failure, bus error);
// 2 usage or configuration error (nothing was opened or sent); 3 the run completed but the
// trace is incomplete (frames dropped by the ring or the kernel, or a write error) — the
// offline tool would refuse it.
#include <pthread.h>
#include <signal.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cinttypes>
#include <cstdio>
#include <exception>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "ilcan/config/robot_config.hpp"
#include "ilcan/control/tables.hpp"
#include "ilcan/io/atomic_file.hpp"
#include "ilcan/drivers/bus_load.hpp"
#include "ilcan/drivers/can_link.hpp"
#include "ilcan/drivers/sdo_runner.hpp"
#include "ilcan/drivers/socketcan_bus.hpp"
#include "ilcan/rt/bus_plan.hpp"
#include "ilcan/rt/clock.hpp"
#include "ilcan/rt/controller.hpp"
#include "ilcan/rt/device_boot.hpp"
#include "ilcan/drivers/nmt.hpp"
#include "ilcan/rt/rt_setup.hpp"
#include "ilcan/rt/runner.hpp"
#include "ilcan/rt/supervisor.hpp"
#include "ilcan/rt/telemetry.hpp"
#include "ilcan/rt/trace_recorder.hpp"

namespace {

using namespace ilcan;

constexpr int kExitCompleted = 0;
constexpr int kExitStopped = 1;
constexpr int kExitConfig = 2;
constexpr int kExitTrace = 3;

// --- signals -----------------------------------------------------------------------------------
// The handler only stores into lock-free atomics (async-signal-safe): the signal number, and a
// stop request to the controller once it exists.
std::atomic<int> g_signal{0};
std::atomic<rt::Controller*> g_controller{nullptr};
static_assert(std::atomic<rt::Controller*>::is_always_lock_free);
static_assert(std::atomic<int>::is_always_lock_free);

std::atomic<int> g_signals{0};  //!< stop signals received so far

// SIGINT, SIGTERM, SIGHUP (the ssh session dropped), SIGQUIT: the first asks for a controlled
// halt, a second one for an immediate stop (each counted by the controller).
extern "C" void on_stop_signal(int sig) {
  g_signal.store(sig, std::memory_order_relaxed);
  g_signals.fetch_add(1, std::memory_order_relaxed);
  rt::Controller* c = g_controller.load(std::memory_order_acquire);
  if (c != nullptr) c->request_stop(sig);
}

void install_signal_handlers() {
  struct sigaction sa {};
  sa.sa_handler = on_stop_signal;
  sigemptyset(&sa.sa_mask);
  sa.sa_flags = 0;  // no SA_RESTART: a boot wait returns with EINTR and sees the signal
  for (const int sig : {SIGINT, SIGTERM, SIGHUP, SIGQUIT}) sigaction(sig, &sa, nullptr);
  // A closed stdout (a dropped pipe to `tee`) must not kill the loop with the drives enabled.
  struct sigaction ignore {};
  ignore.sa_handler = SIG_IGN;
  sigemptyset(&ignore.sa_mask);
  sigaction(SIGPIPE, &ignore, nullptr);
}

// --- options -----------------------------------------------------------------------------------
struct Options {
  std::string config_path;
  std::string tables_path;
  std::string trace_path;
  std::vector<std::string> bus;        //!< interfaces for the configured buses, in order
  int priority = 80;                   //!< SCHED_FIFO priority (0 = leave the policy alone)
  int cpu = -1;                        //!< CPU to pin the loop to (-1 = no pinning)
  bool dry_run = false;
  double report_every_s = 0;           //!< status line period [s] (0 = none)
  std::uint16_t heartbeat_ms = 100;    //!< producer heartbeat given to the devices [ms]
  std::uint32_t feedback_timeout = 3;  //!< cycles without a TPDO before an immediate stop
  std::uint32_t max_overruns = 10;     //!< consecutive overruns before a controlled halt
  std::size_t trace_capacity = 1U << 16;  //!< trace ring slots (power of two)
  bool histograms = false;             //!< print the telemetry histograms too
  std::uint32_t time_scale = 1;        //!< wall period = time_scale x control period
  bool simulation = false;             //!< the robot is simulated (ilcan sim on vcan)
  bool allow_non_rt = false;           //!< run even when the real-time setup fails
};

// Bounds of the knobs that weaken supervision (docs/deployment.md). Beyond them only with
// --simulation, which accepts vcan interfaces only: a real arm never sees these values.
constexpr std::uint32_t kMaxFeedbackTimeoutCycles = 10;
constexpr std::uint32_t kMaxFeedbackTimeoutSim = 100'000;
constexpr std::uint32_t kMaxOverrunsLimit = 100;
constexpr std::uint16_t kMinHeartbeatMs = 10;
constexpr std::uint16_t kMaxHeartbeatMs = 1000;

// A CanBus that has the configured interfaces and sends nowhere: the controller is built on
// it at configure time so that its checks run before any socket is opened.
class NullBus final : public drivers::CanBus {
 public:
  explicit NullBus(const config::RobotConfig& cfg) : cfg_(&cfg) {}
  [[nodiscard]] std::size_t interface_count() const noexcept override {
    return cfg_->buses.size();
  }
  [[nodiscard]] std::string_view interface_name(std::size_t i) const noexcept override {
    return i < cfg_->buses.size() ? std::string_view(cfg_->buses[i].interface) : "";
  }
  [[nodiscard]] bool fd_capable(std::size_t i) const noexcept override {
    return i < cfg_->buses.size() && cfg_->buses[i].fd_data_bitrate != 0;
  }
  drivers::SendResult send(std::size_t, std::span<const drivers::CanFrame> f) noexcept override {
    return {f.size(), drivers::BusStatus::kOk};
  }
  std::size_t receive(std::span<drivers::RxFrame>) noexcept override { return 0; }
  [[nodiscard]] const drivers::BusCounters& counters(std::size_t) const noexcept override {
    return counters_;
  }

 private:
  const config::RobotConfig* cfg_;
  drivers::BusCounters counters_{};
};

std::string rate_text(std::uint32_t bps) {
  char buf[32];
  if (bps % 1'000'000 == 0) {
    std::snprintf(buf, sizeof buf, "%u Mbit/s", bps / 1'000'000);
  } else {
    std::snprintf(buf, sizeof buf, "%u kbit/s", bps / 1000);
  }
  return buf;
}

// --- configure ---------------------------------------------------------------------------------
struct Configured {
  config::RobotConfig cfg;
  control::Tables tables;
  std::vector<std::string> interfaces;  //!< OS interface of configured bus b
  rt::ControllerOptions controller;
  rt::BootOptions boot;
  std::uint64_t max_cycles = 0;         //!< safety bound of the loop [cycles]
};

//! The knobs that weaken supervision: bounded, and beyond the bounds only for a simulated robot
//! on vcan (--simulation). @throws std::invalid_argument naming the knob, the value, the bound.
void check_safety_knobs(const Options& o, const std::vector<std::string>& interfaces) {
  const auto need_sim = [&](const std::string& what) {
    if (!o.simulation)
      throw std::invalid_argument(what + " weakens the supervision of a real robot; allowed only "
                                         "with --simulation (a simulated robot on vcan)");
  };
  if (o.feedback_timeout == 0)
    throw std::invalid_argument("--feedback-timeout: expected >= 1 cycle, found 0");
  if (o.feedback_timeout > kMaxFeedbackTimeoutSim)
    throw std::invalid_argument("--feedback-timeout: expected <= " +
                                std::to_string(kMaxFeedbackTimeoutSim) + " cycles, found " +
                                std::to_string(o.feedback_timeout));
  if (o.feedback_timeout > kMaxFeedbackTimeoutCycles)
    need_sim("--feedback-timeout " + std::to_string(o.feedback_timeout) + " (above " +
             std::to_string(kMaxFeedbackTimeoutCycles) + " cycles)");
  if (o.max_overruns == 0) need_sim("--max-overruns 0 (overruns never stop the robot)");
  if (o.max_overruns > kMaxOverrunsLimit)
    need_sim("--max-overruns " + std::to_string(o.max_overruns) + " (above " +
             std::to_string(kMaxOverrunsLimit) + ")");
  if (o.heartbeat_ms == 0) need_sim("--heartbeat-ms 0 (no device heartbeats watched)");
  if (o.heartbeat_ms != 0 && (o.heartbeat_ms < kMinHeartbeatMs || o.heartbeat_ms > kMaxHeartbeatMs))
    throw std::invalid_argument("--heartbeat-ms: expected 0 (with --simulation) or " +
                                std::to_string(kMinHeartbeatMs) + ".." +
                                std::to_string(kMaxHeartbeatMs) + " ms, found " +
                                std::to_string(o.heartbeat_ms));
  if (o.time_scale != 1) need_sim("--time-scale " + std::to_string(o.time_scale));
  if (o.simulation)
    for (const std::string& i : interfaces)
      if (i.rfind("vcan", 0) != 0)
        throw std::invalid_argument("--simulation: interface '" + i +
                                    "' is not a vcan; a simulated robot runs on vcan only, a "
                                    "real bus gets the full supervision");
}

//! @throws on any configuration problem (the caller exits with 2).
Configured configure(const Options& o) {
  Configured c;
  // The trace is written from the first frame on: over an input it would destroy it.
  io::refuse_output_over_input("--trace", o.trace_path,
                                    {{"--tables", o.tables_path}, {"--config", o.config_path}});
  c.cfg = config::load_robot_config(o.config_path);
  io::refuse_output_over_input("--trace", o.trace_path, {{"the URDF", c.cfg.urdf}});
  c.tables = control::load_tables(o.tables_path, c.cfg);
  rt::check_bus_budget(c.cfg);

  if (!o.bus.empty() && o.bus.size() != c.cfg.buses.size())
    throw std::invalid_argument("--bus names " + std::to_string(o.bus.size()) +
                                " interface(s), the configuration has " +
                                std::to_string(c.cfg.buses.size()) + " bus(es)");
  for (std::size_t b = 0; b < c.cfg.buses.size(); ++b)
    c.interfaces.push_back(o.bus.empty() ? c.cfg.buses[b].interface : o.bus[b]);
  for (std::size_t b = 0; b < c.interfaces.size(); ++b) {
    if (c.interfaces[b].empty() || c.interfaces[b].size() >= 16)
      throw std::invalid_argument("interface name '" + c.interfaces[b] + "' for bus " +
                                  c.cfg.buses[b].name + ": expected 1..15 characters");
    for (std::size_t k = 0; k < b; ++k)
      if (c.interfaces[k] == c.interfaces[b])
        throw std::invalid_argument("interface " + c.interfaces[b] + " given for buses " +
                                    c.cfg.buses[k].name + " and " + c.cfg.buses[b].name);
  }
  if (o.priority < 0 || o.priority > 99)
    throw std::invalid_argument("--priority: expected 0..99, found " + std::to_string(o.priority));
  if (o.report_every_s < 0)
    throw std::invalid_argument("--report-every: expected >= 0 s");
  if (o.time_scale < 1 || o.time_scale > 100)
    throw std::invalid_argument("--time-scale: expected 1..100, found " +
                                std::to_string(o.time_scale));
  check_safety_knobs(o, c.interfaces);
  // The configuration as run: every message (stop reasons, the dry run's bus) names the
  // interface a bus is really on, "can1 (vcan1)" under --bus.
  for (std::size_t b = 0; b < c.interfaces.size(); ++b) c.cfg.buses[b].interface = c.interfaces[b];
  if (o.trace_capacity < 2 || (o.trace_capacity & (o.trace_capacity - 1)) != 0)
    throw std::invalid_argument("--trace-capacity: expected a power of two >= 2, found " +
                                std::to_string(o.trace_capacity));

  c.boot.heartbeat_ms = o.heartbeat_ms;
  c.boot.time_scale = o.time_scale;
  (void)rt::master_consumer_ms(c.cfg, c.boot);  // fits 0x1016 (throws otherwise)
  // Every device's boot parameters (limits that fit their objects, profile writes and skips
  // the boot accepts): refused here, before anything is opened.
  for (std::size_t j = 0; j < c.cfg.joints.size(); ++j)
    (void)rt::drive_boot_config(c.cfg, j, 0, c.boot);
  if (c.cfg.imu) (void)rt::imu_boot_config(c.cfg, 0, c.boot);
  // Devices with an EDS: everything the boot writes must exist there and be writable.
  for (const rt::EdsReport& r : rt::check_eds(c.cfg, c.boot)) {
    if (r.ok()) continue;
    std::vector<std::string> problems;
    for (const auto& f : r.findings)
      if (!f.ok && !f.optional) problems.push_back(r.device + ": " + r.eds + ": " + f.text);
    throw config::ConfigError(problems);
  }
  c.controller.heartbeat_timeout_ms = 3U * o.heartbeat_ms;  // three heartbeats missed
  c.controller.supervisor.feedback_timeout_cycles = o.feedback_timeout;
  c.controller.supervisor.max_consecutive_overruns = o.max_overruns;
  c.max_cycles =
      rt::max_run_cycles(c.controller, c.tables.header.samples, c.cfg.control_period_us);

  // Everything the controller checks (tables vs configuration, sizes), before any socket.
  NullBus null_bus(c.cfg);
  rt::Controller probe(c.cfg, c.tables, null_bus, {}, c.controller);
  (void)probe;
  return c;
}

void print_plan(const Configured& c, const Options& o) {
  const auto plan = rt::cycle_plan(c.cfg);
  const auto& h = c.tables.header;
  std::printf("configure: robot %s, %zu joint(s), control period %u us\n", c.cfg.robot.c_str(),
              c.cfg.joints.size(), c.cfg.control_period_us);
  if (o.time_scale != 1)
    std::printf("configure: SLOW MOTION: cycles every %u us of wall time (--time-scale %u); "
                "only a simulated robot stepped per SYNC (ilcan sim) follows this\n",
                o.time_scale * c.cfg.control_period_us, o.time_scale);
  std::printf("configure: tables %s: trajectory '%s', iteration %u, %zu samples (%.3f s)\n",
              o.tables_path.c_str(), h.trajectory.c_str(), h.iteration, h.samples,
              static_cast<double>(h.samples) * h.sample_period_s);
  std::printf("configure: %-6s %-10s %-22s %6s %10s %7s %6s\n", "bus", "interface", "bit rate",
              "frames", "busy [us]", "load", "limit");
  for (std::size_t b = 0; b < c.cfg.buses.size(); ++b) {
    const auto& bus = c.cfg.buses[b];
    std::string rate = rate_text(bus.bitrate);
    if (bus.fd_data_bitrate != 0) rate += " / FD " + rate_text(bus.fd_data_bitrate);
    std::printf("configure: %-6s %-10s %-22s %6zu %10.1f %6.1f%% %5.0f%%\n", bus.name.c_str(),
                c.interfaces[b].c_str(), rate.c_str(), plan[b].frames.size(),
                plan[b].load.busy_ns / 1000.0, 100.0 * plan[b].load.fraction,
                100.0 * bus.load_limit);
  }
  for (const auto& j : c.cfg.joints)
    std::printf("configure: joint %-4s node %3u on %s (%s)\n", j.name.c_str(), j.node,
                j.bus.c_str(), c.interfaces[c.cfg.bus_index(j.bus)].c_str());
  if (c.cfg.imu)
    std::printf("configure: imu        node %3u on %s (%s)\n", c.cfg.imu->node,
                c.cfg.imu->bus.c_str(), c.interfaces[c.cfg.bus_index(c.cfg.imu->bus)].c_str());
  const auto& co = c.controller;
  std::printf(
      "configure: enable <= %u, settle %u, play %zu, hold %u cycles; heartbeat %u ms (timeout "
      "%u ms), feedback timeout %u cycles, stop after %u consecutive overruns; bound %" PRIu64
      " cycles\n",
      co.enable_timeout_cycles, co.settle_cycles, h.samples, co.final_hold_cycles,
      c.boot.heartbeat_ms, co.heartbeat_timeout_ms, co.supervisor.feedback_timeout_cycles,
      co.supervisor.max_consecutive_overruns, c.max_cycles);
  std::printf("configure: master node %u: heartbeat every %u ms from the loop; every device "
              "consumes it (0x1016, %u ms) and on loss: 0x6007 = %d (%s); RPDO deadline %u ms\n",
              c.cfg.master.node, c.cfg.master.heartbeat_ms, rt::master_consumer_ms(c.cfg, c.boot),
              c.cfg.master.abort_connection,
              c.cfg.master.abort_connection == 0   ? "no action"
              : c.cfg.master.abort_connection == 1 ? "fault"
              : c.cfg.master.abort_connection == 2 ? "disable voltage"
                                                   : "quick stop",
              c.cfg.master.rpdo_timeout_ms * std::max(1U, o.time_scale));
  std::printf("configure: ok (all checks passed)\n");
  std::fflush(stdout);
}

// --- status line (a non-real-time thread reading what the loop publishes) ----------------------
struct LiveStatus {
  std::atomic<std::uint64_t> cycles{0};
  std::atomic<std::uint64_t> overruns{0};
  std::atomic<std::int64_t> max_latency_ns{0};
  std::atomic<std::uint8_t> phase{0};
  std::atomic<std::uint64_t> sample{0};
  std::array<std::atomic<std::uint16_t>, rt::kMaxJoints> statusword{};
  std::atomic<bool> finished{false};
};

void report_loop(LiveStatus& s, double every_s, std::size_t joints) {
  const auto t0 = std::chrono::steady_clock::now();
  auto next = t0 + std::chrono::duration<double>(every_s);
  while (!s.finished.load(std::memory_order_relaxed)) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    const auto now = std::chrono::steady_clock::now();
    if (now < next) continue;
    next += std::chrono::duration_cast<std::chrono::steady_clock::duration>(
        std::chrono::duration<double>(every_s));
    std::string sw;
    for (std::size_t j = 0; j < joints; ++j) {
      char b[8];
      std::snprintf(b, sizeof b, " %04X", s.statusword[j].load(std::memory_order_relaxed));
      sw += b;
    }
    std::printf("status: %.1f s cycle %" PRIu64 " phase %s sample %" PRIu64 " overruns %" PRIu64
                " max latency %.0f us statuswords%s\n",
                std::chrono::duration<double>(now - t0).count(),
                s.cycles.load(std::memory_order_relaxed),
                std::string(rt::to_string(static_cast<rt::Phase>(s.phase.load()))).c_str(),
                s.sample.load(std::memory_order_relaxed),
                s.overruns.load(std::memory_order_relaxed),
                static_cast<double>(s.max_latency_ns.load(std::memory_order_relaxed)) / 1000.0,
                sw.c_str());
    std::fflush(stdout);
  }
}

void print_setup(const char* what, const rt::SetupResult& r) {
  std::printf("activate: %-14s %s: %s\n", what, r.ok ? "ok" : r.warning() ? "warning" : "error",
              r.message.c_str());
}

double us(double ns) { return ns / 1000.0; }

// --- activate, cyclic, report ------------------------------------------------------------------
int run(const Options& o, Configured& c) {
  namespace co = drivers::canopen;
  const auto& cfg = c.cfg;

  // Activate: the links' controllers (libsocketcan): a bus-off, stopped or error-passive one
  // is refused before anything is sent; restart-ms is set where the configuration asks.
  const std::unique_ptr<drivers::CanLinkControl> links = drivers::make_netlink_link_control();
  for (std::size_t b = 0; b < c.interfaces.size(); ++b) {
    const drivers::LinkVerdict v = drivers::judge_link(links->query(c.interfaces[b]),
                                                       cfg.buses[b].restart_ms);
    if (!v.ok) {
      std::fprintf(stderr, "ilcan-rt: bus %s: %s\n", cfg.buses[b].name.c_str(), v.message.c_str());
      return kExitStopped;
    }
    std::printf("activate: link   %s%s\n", v.warning ? "warning: " : "", v.message.c_str());
    if (v.set_restart) {
      const drivers::LinkResult r =
          links->configure(c.interfaces[b], {0, cfg.buses[b].restart_ms});
      if (!r.ok) {
        std::fprintf(stderr, "ilcan-rt: bus %s: %s\n", cfg.buses[b].name.c_str(),
                     r.message.c_str());
        return kExitStopped;
      }
      std::printf("activate: link   %s\n", r.message.c_str());
    }
  }

  // Activate: links. Own messages on: the trace sees the controller's frames as TX echoes.
  drivers::SocketCanOptions so;
  so.interfaces = c.interfaces;
  so.receive_own = true;
  so.enable_fd = true;
  so.rcvbuf_bytes = 1 << 20;  // room for a boot's burst and a late cycle (kernel may cap it)
  std::unique_ptr<drivers::SocketCanBus> bus;
  try {
    bus = std::make_unique<drivers::SocketCanBus>(so);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "ilcan-rt: cannot open the CAN interfaces: %s\n", e.what());
    return kExitStopped;
  }
  for (std::size_t b = 0; b < c.interfaces.size(); ++b) {
    const bool want_fd = cfg.buses[b].fd_data_bitrate != 0;
    std::printf("activate: opened %s for bus %s (%s)\n", c.interfaces[b].c_str(),
                cfg.buses[b].name.c_str(), bus->fd_capable(b) ? "CAN FD" : "classic CAN");
    if (want_fd && !bus->fd_capable(b)) {
      std::fprintf(stderr,
                   "ilcan-rt: bus %s is configured as CAN FD but %s is not FD-capable (mtu 72 "
                   "expected)\n",
                   cfg.buses[b].name.c_str(), c.interfaces[b].c_str());
      return kExitStopped;
    }
  }

  // The trace writer thread (SocketCAN stamps are wall-clock already: epoch 0).
  rt::TraceRecorder trace(o.trace_path, c.interfaces, o.trace_capacity, 0);
  trace.start();
  std::printf("activate: trace -> %s (ring %zu frames, writer thread started)\n",
              o.trace_path.c_str(), o.trace_capacity);

  LiveStatus status;
  std::thread reporter;
  if (o.report_every_s > 0)
    reporter = std::thread(report_loop, std::ref(status), o.report_every_s, cfg.joints.size());
  struct Join {
    LiveStatus& s;
    std::thread& t;
    ~Join() {
      s.finished.store(true);
      if (t.joinable()) t.join();
    }
  } join{status, reporter};

  // Boot over SDO on the wall clock; a signal aborts it (nothing is enabled yet).
  co::BusClock wall = co::wall_clock();
  co::BusClock clock{wall.now, [w = wall.wait](std::int64_t until) {
                       if (g_signal.load(std::memory_order_relaxed) != 0)
                         throw std::runtime_error("interrupted by signal " +
                                                  std::to_string(g_signal.load()));
                       w(until);
                     }};
  try {
    co::SdoRunner runner(*bus, clock, [&trace](const drivers::RxFrame& f) {
      (void)trace.record(f);
    });
    std::printf("activate: booting %zu drive(s)%s over SDO ...\n", cfg.joints.size(),
                cfg.imu ? " and the IMU" : "");
    std::fflush(stdout);
    const auto infos = rt::boot_devices(runner, cfg, {}, c.boot);
    std::size_t deadlines = 0;
    for (const auto& i : infos) deadlines += i.rpdo_timeout_set ? 1 : 0;
    for (const auto& i : infos)  // optional objects a drive lacks (canopen_boot.hpp)
      for (const auto& n : i.notes) std::printf("activate: note: %s\n", n.c_str());
    std::printf("activate: boot ok (%zu drive(s) in CST, heartbeat %u ms, master heartbeat "
                "consumed by every device, RPDO deadline on %zu of %zu drives; every node "
                "pre-operational until the first cycle starts it), "
                "%" PRIu64 " frames received\n",
                infos.size(), c.boot.heartbeat_ms, deadlines, infos.size(),
                runner.frames_received());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "ilcan-rt: boot failed: %s\n", e.what());
    trace.close();
    std::printf("trace: %" PRIu64 " frames written, %" PRIu64 " dropped -> %s\n", trace.written(),
                trace.dropped(), o.trace_path.c_str());
    return kExitStopped;
  }

  rt::Controller controller(cfg, c.tables, *bus, {}, c.controller);
  controller.exchange().set_frame_observer(&rt::TraceRecorder::observer, &trace);
  // The wall period of the loop; the controller itself always computes with the control
  // period (--time-scale: a simulator that steps its plant per SYNC sees the same robot).
  const std::int64_t period_ns =
      static_cast<std::int64_t>(o.time_scale) * cfg.control_period_us * 1000;
  rt::CycleTelemetry telemetry(period_ns);

  // Real-time setup of this thread, after every allocation and helper thread. A step that
  // fails refuses the run (the drives are started but not enabled: NMT stop, exit 1) unless
  // --allow-non-rt or --simulation says timing does not matter.
  bool rt_ok = true;
  const auto setup = [&](const char* what, const rt::SetupResult& r) {
    print_setup(what, r);
    rt_ok = rt_ok && r.ok;
  };
  setup("lock memory", rt::lock_memory());
  setup("prefault stack", rt::prefault_stack(512 * 1024));
  if (o.priority > 0) {
    setup("SCHED_FIFO", rt::set_sched_fifo(o.priority));
  } else {
    std::printf("activate: %-14s skipped (--priority 0)\n", "SCHED_FIFO");
    rt_ok = false;
  }
  if (o.cpu >= 0) {
    setup("CPU affinity", rt::set_cpu_affinity(o.cpu));
  } else {
    std::printf("activate: %-14s skipped (no --cpu)\n", "CPU affinity");
  }
  print_setup("flush to zero", rt::enable_flush_to_zero());  // denormals: no slow cycles
  rt::CpuDmaLatencyHold dma_latency(0);
  print_setup("DMA latency 0", dma_latency.result());
  std::fflush(stdout);
  if (!rt_ok && !o.allow_non_rt && !o.simulation) {
    std::fprintf(stderr,
                 "ilcan-rt: the real-time setup failed (see the activate lines); refusing to "
                 "drive a robot without locked memory and SCHED_FIFO. Give the capabilities "
                 "(docs/deployment.md) or, knowingly, --allow-non-rt\n");
    for (std::size_t b = 0; b < c.interfaces.size(); ++b)
      (void)drivers::canopen::send_nmt(*bus, b, co::NmtCommand::kStop, co::kNmtAllNodes);
    trace.close();
    return kExitStopped;
  }

  // Cyclic: the one loop (rt::Runner) on CLOCK_MONOTONIC with absolute sleeps.
  rt::MonotonicClock mono;
  g_controller.store(&controller, std::memory_order_release);
  for (int k = g_signals.load(); k > 0; --k) controller.request_stop(g_signal.load());
  const std::int64_t t_start = mono.now_ns();
  controller.activate(t_start);
  rt::RunnerOptions ro;
  ro.period_ns = period_ns;
  ro.first_deadline_ns = t_start + period_ns;
  ro.max_cycles = c.max_cycles;
  rt::Runner loop(controller, mono, ro, &telemetry, &trace);
  struct HookCtx {
    LiveStatus* status;
    const rt::Controller* controller;
    const rt::CycleTelemetry* telemetry;
    std::size_t joints;
  } hook_ctx{&status, &controller, &telemetry, cfg.joints.size()};
  loop.set_hook(
      [](void* ctx, const rt::CycleInfo& info, const rt::Tick&) noexcept {
        auto& h = *static_cast<HookCtx*>(ctx);
        h.status->cycles.store(info.cycle + 1, std::memory_order_relaxed);
        h.status->phase.store(static_cast<std::uint8_t>(info.phase), std::memory_order_relaxed);
        h.status->sample.store(info.sample, std::memory_order_relaxed);
        h.status->overruns.store(h.telemetry->overruns(), std::memory_order_relaxed);
        h.status->max_latency_ns.store(h.telemetry->latency().max_ns(),
                                       std::memory_order_relaxed);
        for (std::size_t j = 0; j < h.joints; ++j)
          h.status->statusword[j].store(h.controller->statusword(j), std::memory_order_relaxed);
      },
      &hook_ctx);
  const rt::RunSummary run = loop.run();
  const bool bounded = run.bounded;
  const std::uint64_t clock_errors = run.clock_errors;
  g_controller.store(nullptr, std::memory_order_release);
  const std::int64_t t_end = mono.now_ns();

  // The echoes of the last frames (NMT stop) still belong in the trace.
  {
    std::array<drivers::RxFrame, 64> rx{};
    const std::int64_t until = mono.now_ns() + 20'000'000;
    while (mono.now_ns() < until) {
      const std::size_t n = bus->receive(rx);
      for (std::size_t i = 0; i < n; ++i) (void)trace.record(rx[i]);
      if (n == 0) std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
  }
  std::string trace_error;
  try {
    trace.close();
  } catch (const std::exception& e) {
    trace_error = e.what();
  }

  // Report.
  std::printf("\nreport: %" PRIu64 " cycles in %.3f s, table started at cycle %" PRId64 "\n",
              controller.cycles(), static_cast<double>(t_end - t_start) * 1e-9,
              controller.play_start_cycle());
  const auto line = [](const char* name, const rt::Distribution& d) {
    std::printf("report: %-8s min %9.1f  mean %9.1f  p99 %9.1f  max %9.1f us\n", name,
                us(static_cast<double>(d.min_ns())), us(d.mean_ns()),
                us(static_cast<double>(d.quantile_ns(0.99))), us(static_cast<double>(d.max_ns())));
  };
  line("period", telemetry.period());
  line("exec", telemetry.exec());
  line("latency", telemetry.latency());
  std::printf("report: overruns %" PRIu64 " (max %" PRIu64 " in a row), grid points skipped %" PRIu64
              ", clock errors %" PRIu64 "\n",
              telemetry.overruns(), telemetry.max_consecutive_overruns(), telemetry.skipped(),
              clock_errors);
  if (o.histograms) std::printf("%s", rt::format_report(telemetry, true).c_str());
  for (std::size_t b = 0; b < c.interfaces.size(); ++b) {
    const drivers::BusCounters& k = bus->counters(b);
    std::printf("report: %-8s tx %" PRIu64 " rx %" PRIu64 " (error frames %" PRIu64
                ") tx ENOBUFS %" PRIu64 " EAGAIN %" PRIu64 " rx dropped %" PRIu64
                " os errors %" PRIu64 "\n",
                c.interfaces[b].c_str(), k.tx_frames, k.rx_frames, k.rx_error_frames,
                k.tx_enobufs, k.tx_eagain, k.rx_dropped, k.os_errors);
  }
  // Frames the kernel dropped for us (SO_RXQ_OVFL) never reached the trace either.
  std::uint64_t kernel_drops = 0;
  for (std::size_t b = 0; b < c.interfaces.size(); ++b) kernel_drops += bus->counters(b).rx_dropped;
  if (kernel_drops > 0)
    std::printf("report: the kernel dropped %" PRIu64 " received frame(s) (socket buffer full): "
                "the trace is incomplete\n",
                kernel_drops);
  const bool trace_ok = trace.dropped() == 0 && trace_error.empty() && kernel_drops == 0;
  std::printf("report: trace %" PRIu64 " frames written, %" PRIu64 " dropped -> %s%s%s\n",
              trace.written(), trace.dropped(), o.trace_path.c_str(),
              trace_ok ? "" : "  ERROR: trace incomplete", trace_error.empty() ? "" : ": ");
  if (!trace_error.empty()) std::printf("report: %s\n", trace_error.c_str());
  if (trace.out_of_order() > 0)
    std::printf("report: trace: %" PRIu64 " frame(s) arrived too late to be put in time order\n",
                trace.out_of_order());
  if (controller.supervisor().later_causes() > 0)
    std::printf("report: %" PRIu64 " later stop cause(s) after the first\n",
                controller.supervisor().later_causes());
  // The cause that cut a controlled halt short (a drive fault in the halt, a second signal).
  if (controller.supervisor().escalation().stopped())
    std::printf("report: the halt escalated: %s\n",
                rt::describe(controller.supervisor().escalation(), cfg).c_str());
  if (controller.completed()) {
    std::printf("report: completed: the table played to its end, drives disabled, NMT stopped\n");
  } else {
    const std::string why = controller.reason().stopped()
                                ? rt::describe(controller.reason(), cfg)
                                : std::string(bounded ? "the loop bound was reached"
                                                          : "the loop ended without a reason");
    std::printf("report: STOPPED: %s\n", why.c_str());
    // A lost bus: what its controller says now (restart-ms brings a bus-off one back; the
    // drives there stopped on the master heartbeat and need a fault reset, i.e. a new boot).
    for (std::size_t b = 0; b < c.interfaces.size(); ++b)
      if (controller.exchange().bus_lost(b)) {
        const drivers::LinkInfo li = links->query(c.interfaces[b]);
        const std::string hint =
            li.is_virtual        ? " (virtual link)"
            : li.restart_ms == 0 ? "; restart it by hand: ip link set " + c.interfaces[b] +
                                       " type can restart"
                                 : "";
        std::printf("report: bus %s (%s) lost: link now %s, restart-ms %u%s\n",
                    cfg.buses[b].name.c_str(), c.interfaces[b].c_str(),
                    drivers::to_string(li.state), li.restart_ms, hint.c_str());
      }
  }
  std::fflush(stdout);
  if (!controller.completed()) return kExitStopped;
  return trace_ok ? kExitCompleted : kExitTrace;
}

}  // namespace

int main(int argc, char** argv) {
  Options o;
  CLI::App app{
      "ilcan-rt — plays one tables file on the robot over SocketCAN at the configured control "
      "period and records the candump trace the offline tool learns from.\n"
      "configure (config, tables, bus budget) -> activate (links, trace, CiA 402 boot over SDO, "
      "real-time setup) -> cyclic -> shutdown -> report.\n"
      "Stop with SIGINT/SIGTERM/SIGHUP/SIGQUIT: a controlled halt, then the drives are "
      "disabled; a second signal: an immediate stop. If ilcan-rt dies, the drives stop "
      "themselves: every one consumes its heartbeat (0x1016) and reacts per 0x6007."};
  app.footer(
      "Exit codes: 0 completed (table played, normal shutdown, trace complete); 1 stopped for "
      "another reason (operator, supervisor, boot or bus failure); 2 usage or configuration "
      "error (nothing opened or sent); 3 completed but the trace lost frames.");
  app.add_option("-c,--config", o.config_path, "robot configuration YAML (e.g. config/default.yaml)")
      ->required()
      ->check(CLI::ExistingFile);
  app.add_option("-t,--tables", o.tables_path,
                 "tables file of this iteration (validated against the configuration)")
      ->required()
      ->check(CLI::ExistingFile);
  app.add_option("--trace", o.trace_path,
                 "candump -l log written by the controller (every frame, both directions)")
      ->required();
  app.add_option("--bus", o.bus,
                 "interfaces for the configured buses, in configuration order, comma separated "
                 "(e.g. vcan0,vcan1,vcan2); default: each bus's configured interface")
      ->delimiter(',');
  app.add_option("--priority", o.priority,
                 "SCHED_FIFO priority of the control loop, 1..99 (0: leave the scheduling "
                 "policy alone); needs CAP_SYS_NICE, else a warning")
      ->capture_default_str();
  app.add_option("--cpu", o.cpu, "pin the control loop to this CPU (e.g. an isolcpus one)");
  app.add_flag("--dry-run", o.dry_run,
               "configure only: check everything, print the plan, open nothing, exit 0");
  app.add_option("--report-every", o.report_every_s,
                 "print a status line every S seconds from a non-real-time thread (0: off)")
      ->capture_default_str();
  app.add_option("--heartbeat-ms", o.heartbeat_ms,
                 "producer heartbeat every device is given at boot [ms]; the controller stops "
                 "when one is silent for 3 periods (0: no heartbeats)")
      ->capture_default_str();
  app.add_option("--feedback-timeout", o.feedback_timeout,
                 "cycles a drive may stay without a TPDO before an immediate stop (raise it "
                 "only on slow test machines)")
      ->capture_default_str();
  app.add_option("--max-overruns", o.max_overruns,
                 "consecutive overruns before a controlled halt (raise it only on slow test "
                 "machines)")
      ->capture_default_str();
  app.add_option("--trace-capacity", o.trace_capacity,
                 "frames the trace ring holds (power of two)")
      ->capture_default_str();
  app.add_flag("--histograms", o.histograms, "print the telemetry histograms in the report");
  app.add_flag("--allow-non-rt", o.allow_non_rt,
               "run even when locking memory or SCHED_FIFO fails (or --priority 0): timing is "
               "then not guaranteed; never on a robot that moves fast");
  app.add_flag("--simulation", o.simulation,
               "the robot is simulated (ilcan sim) on vcan interfaces: allows the knobs that "
               "weaken supervision (--time-scale, --feedback-timeout above 10, --max-overruns "
               "0 or above 100, --heartbeat-ms 0) and runs without the real-time setup; refused "
               "for any interface that is not a vcan");
  app.add_option("--time-scale", o.time_scale,
                 "slow motion for machines that cannot hold the control period (an emulator, "
                 "a debug build): one cycle every K control periods of wall time, the "
                 "controller still computing with the control period. Only for a simulated "
                 "robot that steps per SYNC (ilcan sim), never for a real one; analyse the "
                 "trace with the same --time-scale")
      ->capture_default_str();

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    return rc == 0 ? 0 : kExitConfig;
  }

  install_signal_handlers();
  std::optional<Configured> c;
  try {
    c.emplace(configure(o));
  } catch (const std::exception& e) {
    std::fflush(stdout);
    std::fprintf(stderr, "ilcan-rt: configuration error: %s\n", e.what());
    return kExitConfig;
  }
  print_plan(*c, o);
  if (o.dry_run) {
    std::printf("dry run: nothing opened, nothing sent\n");
    return 0;
  }
  try {
    return run(o, *c);
  } catch (const std::exception& e) {
    std::fflush(stdout);
    std::fprintf(stderr, "ilcan-rt: %s\n", e.what());
    return kExitStopped;
  }
}
