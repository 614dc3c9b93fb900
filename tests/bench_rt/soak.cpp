// ilcan_soak: a soak benchmark of ilcan-rt's loop. One hour (by default) of simulated time in
// lockstep: rt::Runner → Controller → BusExchange with the trace recorder, against the virtual
// robot (elastic plant, CiA 402 drive emulators, IMU) on the simulated buses. Every few seconds
// a fault is injected; the controller's safe stop ends the run and a new run recovers, as a new
// ilcan-rt process would: the devices are booted again (with fault reset), a new table starts
// where the arm stands (the brakes hold it while the drives are disabled), a new trace file is
// opened. The faults take turns, one kind per run:
//   drive-fault     a drive faults (EMCY 0x2310, over-current), the others must be stopped too
//   heartbeat       a drive's heartbeats stop (the drive itself goes on)
//   tpdo-lost       a drive's TPDO1 stops reaching the controller (feedback missing)
//   emcy-warning    a drive reports a warning (EMCY 0x4210, the drive stays enabled)
//   main-voltage    a drive loses its DC link (leaves operation enabled on its own)
//   power-cycle     a drive loses power for 50 ms and boots again
//   foreign-nmt     another master sends an NMT command on the bus
//   error-passive   the controller's bus goes error passive (error frames)
//   bus-off         one bus goes bus-off (error frame)
//   operator        SIGINT-like stop request
//   master-dies     the controller stops dead mid-cycle (no safe stop, as under kill -9): the
//                   drives must leave operation enabled on their own (heartbeat consumer 0x1016,
//                   abort connection 0x6007, RPDO deadline)
// Each kind comes in turn in each phase of the controller's lifecycle: while the drives are being
// enabled, while settling on the first sample, while playing, in the final hold, and in the middle
// of a controlled halt (an operator stop first, then the fault: the stop must escalate or go on).
// It reports per kind and per phase: how often it came, the stop causes seen, and the time from the fault to
// every drive out of operation enabled (from the drive emulators' own state; "ended": a heartbeat
// lost late in the final hold, noticed only after the normal end had disabled the drives); over the whole
// soak: operator new/malloc calls inside the cyclic loop, heap in use and RSS between runs (after
// every kind ran twice, and before the last run), frames lost by the trace recorder or the controller's receive ring.
//
// It measures and reports; it asserts nothing about time. The exit status is 1 when a run did
// not stop for its fault, a drive stayed enabled, a boot failed, the loop allocated, memory grew
// or frames were lost. Not in CI (an hour of simulated time takes minutes): scripts/soak.sh.
//
// Usage: ilcan_soak [--minutes M] [--fault-every-s S] [--seed N] [--trace-dir DIR] [--config C]
#include <malloc.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include "ilcan/config/robot_config.hpp"
#include "ilcan/control/tables.hpp"
#include "ilcan/drivers/error_frame.hpp"
#include "ilcan/drivers/sdo_runner.hpp"
#include "ilcan/model/dynamics.hpp"
#include "ilcan/model/robot_model.hpp"
#include "ilcan/rt/device_boot.hpp"
#include "ilcan/rt/runner.hpp"
#include "ilcan/rt/trace_recorder.hpp"
#include "ilcan/sim/device_rig.hpp"
#include "ilcan/sim/robot_physics.hpp"

#include "alloc_counter.hpp"
#include "forwarding_bus.hpp"

using namespace ilcan;
namespace co = drivers::canopen;
using DriveState = co::DriveState;

namespace {

enum class Fault : std::uint8_t {
  kDriveFault,
  kHeartbeat,
  kTpdoLost,
  kEmcyWarning,
  kMainVoltage,
  kPowerCycle,
  kForeignNmt,
  kErrorPassive,
  kBusOff,
  kOperator,
  kMasterDies,
};
constexpr std::size_t kFaultKinds = 11;
constexpr std::array<const char*, kFaultKinds> kFaultNames{
    "drive-fault", "heartbeat",     "tpdo-lost", "emcy-warning", "main-voltage", "power-cycle",
    "foreign-nmt", "error-passive", "bus-off",   "operator",     "master-dies"};

// In front of the controller's port, allocation-free: drops joint `joint`'s TPDO1 while
// `drop_tpdo` is set, and hands the controller one frame queued by `inject`.
class FaultBus final : public test::ForwardingBus {
 public:
  using ForwardingBus::ForwardingBus;
  std::size_t receive(std::span<drivers::RxFrame> out) noexcept override {
    std::size_t n = 0;
    if (pending_ && !out.empty()) {
      out[0] = injected_;
      pending_ = false;
      n = 1;
    }
    const std::size_t got = inner_.receive(out.subspan(n));
    std::size_t w = n;
    for (std::size_t i = n; i < n + got; ++i) {
      if (drop_id_ != 0 && out[i].frame.id == drop_id_ && !out[i].tx_echo) continue;
      out[w++] = out[i];
    }
    return w;
  }
  void inject(const drivers::CanFrame& f, std::uint8_t iface) noexcept {
    injected_.frame = f;
    injected_.iface = iface;
    injected_.tx_echo = false;
    injected_.t_ns = 0;
    pending_ = true;
  }
  void drop(std::uint32_t id) noexcept { drop_id_ = id; }

 private:
  drivers::RxFrame injected_{};
  bool pending_ = false;
  std::uint32_t drop_id_ = 0;
};

// The phase of the controller's lifecycle the fault comes in.
enum class When : std::uint8_t { kEnabling, kSettling, kPlaying, kHolding, kHalting };
constexpr std::size_t kWhens = 5;
constexpr std::array<const char*, kWhens> kWhenNames{"enabling", "settling", "playing",
                                                     "holding", "halting"};

struct Options {
  double minutes = 60.0;
  double fault_every_s = 5.0;
  std::uint64_t seed = 1;
  std::string trace_dir = "/tmp";
  std::string config = std::string(ILCAN_SOURCE_DIR) + "/config/default.yaml";
};

// One run's plan and what the hook saw.
struct RunState {
  sim::DeviceRig* rig = nullptr;
  FaultBus* bus = nullptr;
  rt::Controller* ctl = nullptr;
  const config::RobotConfig* cfg = nullptr;
  Fault fault = Fault::kDriveFault;
  When when = When::kPlaying;
  std::size_t joint = 0;            // the joint the fault hits
  std::uint64_t fault_cycle = 0;    // kPlaying/kHalting: the cycle after which it comes
  std::uint32_t in_phase_at = 0;    // other phases: the cycle of that phase it comes in
  std::uint32_t in_phase = 0;       // cycles seen in the target phase so far
  bool stop_requested = false;      // kHalting: the operator stop that starts the halt
  std::uint32_t enabling_cycles = 0;  // cycles that ended in kEnabling
  bool injected = false;
  bool master_dead = false;         // kMasterDies: the loop stops at once
  std::int64_t fault_ns = -1;       // simulated time of the injection [ns]
  std::int64_t disabled_ns = -1;    // first time every drive was out of operation enabled [ns]
  std::int64_t power_on_ns = -1;    // kPowerCycle: when the drive gets power back [ns]
  std::int64_t now_ns = 0;
};

// Every drive out of operation enabled (or without power: no torque either way).
bool all_out_of_operation(sim::DeviceRig& rig) noexcept {
  for (std::size_t j = 0; j < rig.drive_count(); ++j)
    if (rig.drive(j).device().powered() &&
        rig.drive(j).state() == DriveState::kOperationEnabled)
      return false;
  return true;
}

void inject(RunState& s) noexcept {
  sim::DeviceRig& rig = *s.rig;
  sim::DriveEmulator& d = rig.drive(s.joint);
  const auto& jc = s.cfg->joints[s.joint];
  const auto iface = static_cast<std::uint8_t>(s.cfg->bus_index(jc.bus));
  switch (s.fault) {
    case Fault::kDriveFault: d.inject_fault(0x2310); break;
    case Fault::kHeartbeat: d.comm_faults().heartbeat_silent = true; break;
    case Fault::kTpdoLost: s.bus->drop(0x180U + jc.node); break;
    case Fault::kEmcyWarning: d.raise_emcy(0x4210); break;
    case Fault::kMainVoltage: d.set_main_voltage(false); break;
    case Fault::kPowerCycle:
      d.set_power(false);
      s.power_on_ns = s.now_ns + 50'000'000;
      break;
    case Fault::kForeignNmt: {
      drivers::CanFrame f;
      f.id = 0x000;
      f.len = 2;
      f.data[0] = 0x80;  // enter pre-operational, all nodes: a second master
      f.data[1] = 0x00;
      s.bus->inject(f, iface);
      break;
    }
    case Fault::kErrorPassive:
      s.bus->inject(drivers::make_error_frame(drivers::kErrCrtl | drivers::kErrCnt,
                                              drivers::kCtrlRxPassive, 0, 130),
                    iface);
      break;
    case Fault::kBusOff:
      s.bus->inject(drivers::make_error_frame(drivers::kErrBusOff | drivers::kErrCnt, 0, 255, 0),
                    iface);
      break;
    case Fault::kOperator: s.ctl->request_stop(2); break;
    case Fault::kMasterDies: s.master_dead = true; break;
  }
}

void hook(void* ctx, const rt::CycleInfo& info, const rt::Tick& tick) noexcept {
  auto& s = *static_cast<RunState*>(ctx);
  s.now_ns = tick.deadline_ns;
  if (info.phase == rt::Phase::kEnabling) ++s.enabling_cycles;
  if (!s.injected) {
    bool now = false;
    const auto in = [&](rt::Phase p) { return info.phase == p && ++s.in_phase >= s.in_phase_at; };
    switch (s.when) {
      case When::kEnabling:  // at its in_phase_at-th cycle, or at its end when it is shorter
        now = in(rt::Phase::kEnabling) || (info.phase != rt::Phase::kEnabling && s.in_phase > 0);
        break;
      case When::kSettling: now = in(rt::Phase::kSettling); break;
      case When::kPlaying: now = info.playing && info.cycle >= s.fault_cycle; break;
      case When::kHolding: now = in(rt::Phase::kHolding); break;
      case When::kHalting:
        if (!s.stop_requested && info.playing && info.cycle >= s.fault_cycle) {
          s.ctl->request_stop(2);
          s.stop_requested = true;
        }
        now = in(rt::Phase::kHalting);
        break;
    }
    if (now) {
      s.injected = true;
      s.fault_ns = s.now_ns;
      inject(s);
    }
  }
  if (s.power_on_ns >= 0 && s.now_ns >= s.power_on_ns) {
    s.rig->drive(s.joint).set_power(true);
    s.power_on_ns = -1;
  }
  if (s.injected && s.disabled_ns < 0 && all_out_of_operation(*s.rig)) s.disabled_ns = s.now_ns;
}

// A slow gravity-compensated move of ±0.05 rad per joint from where the arm stands now, back
// towards home, 4 s per period: the table a user would make for the next run.
control::Tables move_from_here(const config::RobotConfig& cfg, const model::RobotModel& m,
                               model::ModelWorkspace& ws, const sim::PlantState& x,
                               std::size_t samples) {
  control::TablesHeader h;
  h.robot = cfg.robot;
  h.trajectory = "soak-move";
  h.sample_period_s = static_cast<double>(cfg.control_period_us) * 1e-6;
  h.joints = cfg.joints.size();
  h.samples = samples;
  control::Tables t = control::Tables::zeros(h);
  const model::JointVector q0 = x.q_l;
  const model::JointVector home = sim::home_posture();
  model::JointVector dir;
  for (int i = 0; i < q0.size(); ++i) dir(i) = q0(i) > home(i) ? -1.0 : 1.0;
  const model::JointVector g0 = model::gravity_torque(m, ws, q0);
  for (std::size_t k = 0; k < samples; ++k) {
    const double ts = static_cast<double>(k) * h.sample_period_s;
    const double s = 0.5 * (1.0 - std::cos(2.0 * std::numbers::pi * ts / 4.0));
    const model::JointVector q = q0 + 0.05 * s * dir;
    const model::JointVector g = model::gravity_torque(m, ws, q);
    for (std::size_t i = 0; i < h.joints; ++i) {
      const auto& jc = cfg.joints[i];
      const int ii = static_cast<int>(i);
      t.reference_rad[t.at(k, i)] =
          x.q_m(ii) + jc.gear_ratio * ((q(ii) - q0(ii)) + (g(ii) - g0(ii)) / jc.elastic.stiffness);
      t.feedforward_Nm[t.at(k, i)] = g(ii) / jc.gear_ratio;
    }
  }
  return t;
}

std::uint64_t heap_in_use() noexcept { return mallinfo2().uordblks; }

std::uint64_t rss_bytes() {
  long pages = 0, resident = 0;
  if (FILE* f = std::fopen("/proc/self/statm", "r")) {
    if (std::fscanf(f, "%ld %ld", &pages, &resident) != 2) resident = 0;
    std::fclose(f);
  }
  return static_cast<std::uint64_t>(resident) * static_cast<std::uint64_t>(sysconf(_SC_PAGESIZE));
}

[[noreturn]] void usage(const char* why) {
  std::fprintf(stderr,
               "ilcan_soak: %s\nusage: ilcan_soak [--minutes M] [--fault-every-s S] [--seed N] "
               "[--trace-dir DIR] [--config C]\n",
               why);
  std::exit(2);
}

Options parse(int argc, char** argv) {
  Options o;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--help" || a == "-h") {
      std::printf("ilcan_soak: simulated hours of ilcan-rt's loop with a fault every few seconds "
                  "(see tests/bench_rt/soak.cpp)\nusage: ilcan_soak [--minutes M=60] "
                  "[--fault-every-s S=5] [--seed N=1] [--trace-dir DIR=/tmp] [--config C]\n");
      std::exit(0);
    }
    if (i + 1 >= argc) usage(("missing value after " + a).c_str());
    const char* v = argv[++i];
    char* end = nullptr;
    if (a == "--minutes") {
      o.minutes = std::strtod(v, &end);
      if (*end != '\0' || !(o.minutes > 0.0 && o.minutes <= 24 * 60.0))
        usage("--minutes: expected a number in (0, 1440]");
    } else if (a == "--fault-every-s") {
      o.fault_every_s = std::strtod(v, &end);
      if (*end != '\0' || !(o.fault_every_s >= 2.0 && o.fault_every_s <= 600.0))
        usage("--fault-every-s: expected a number in [2, 600]");
    } else if (a == "--seed") {
      o.seed = std::strtoull(v, &end, 10);
      if (*end != '\0') usage("--seed: expected an unsigned integer");
    } else if (a == "--trace-dir") {
      o.trace_dir = v;
    } else if (a == "--config") {
      o.config = v;
    } else {
      usage(("unknown option " + a).c_str());
    }
  }
  return o;
}

struct KindStats {
  std::uint64_t runs = 0;
  std::uint64_t not_stopped = 0;     // the run ended without stopping for its fault
  std::uint64_t left_enabled = 0;    // a drive was still in operation enabled at the end
  std::uint64_t ended_first = 0;     // the normal end came before the fault was noticed
  std::array<std::uint64_t, 64> causes{};
  std::vector<double> reaction_ms;   // fault → every drive out of operation enabled
};

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  const auto k = static_cast<std::size_t>(std::lround(p * static_cast<double>(v.size() - 1)));
  return v[k];
}

int soak(const Options& opt) {
  const config::RobotConfig cfg = config::load_robot_config(opt.config);
  const model::RobotModel m = model::RobotModel::from_config(cfg);
  model::ModelWorkspace ws(m);
  sim::RigOptions ro;
  ro.seed = opt.seed;
  ro.physics = sim::PhysicsOptions{};
  ro.physics->seed = opt.seed;
  ro.physics->initial_q_l = sim::home_posture();
  ro.physics->tracker.capacity = 0;  // no scoring here: the tracker only counts
  sim::DeviceRig rig(cfg, ro);
  std::vector<std::string> names;
  for (const auto& b : cfg.buses) names.push_back(b.interface);
  const std::string trace_path = opt.trace_dir + "/ilcan-soak-trace.log";
  std::mt19937_64 rng(opt.seed);

  const std::int64_t start_ns = rig.network().now_ns();
  const auto end_ns = start_ns + static_cast<std::int64_t>(opt.minutes * 60e9);
  const auto period_ns = static_cast<std::int64_t>(cfg.control_period_us) * 1000;
  const auto fault_every = static_cast<std::uint64_t>(opt.fault_every_s * 1e9 /
                                                      static_cast<double>(period_ns));
  std::array<KindStats, kFaultKinds> stats{};
  std::array<KindStats, kWhens> phase_stats{};
  // The longest fault-to-every-drive-out time per kind and phase [ms] (-1: none seen yet).
  std::array<std::array<double, kWhens>, kFaultKinds> worst_ms{};
  for (auto& r : worst_ms) r.fill(-1.0);
  // Reserved up front, so that the soak's own bookkeeping does not grow the heap it watches.
  for (KindStats& k : stats) k.reaction_ms.reserve(static_cast<std::size_t>(opt.minutes * 30) + 16);
  for (KindStats& k : phase_stats)
    k.reaction_ms.reserve(static_cast<std::size_t>(opt.minutes * 30) + 16);
  std::uint64_t runs = 0, loop_allocs = 0, cycles = 0, trace_dropped = 0, trace_written = 0;
  std::uint64_t boot_failures = 0;
  std::uint32_t enabling_min = ~0U, enabling_max = 0;  // of runs without a fault in enabling
  std::uint64_t heap_first = 0, rss_first = 0, heap_max = 0, rss_max = 0;
  std::uint64_t heap_last = 0, rss_last = 0;
  const auto wall0 = std::chrono::steady_clock::now();
  double next_report_s = 600.0;
  std::printf("ilcan_soak: %.0f min of simulated time, a fault every ~%.0f s (seed %llu, %s)\n",
              opt.minutes, opt.fault_every_s, static_cast<unsigned long long>(opt.seed),
              opt.config.c_str());

  while (rig.network().now_ns() < end_ns) {
    // Memory between runs, when no run's objects are alive: what a leak would grow.
    heap_last = heap_in_use();
    rss_last = rss_bytes();
    if (runs == 2 * kFaultKinds) {  // every kind has run twice: the working set is there
      heap_first = heap_last;
      rss_first = rss_last;
    }
    heap_max = std::max(heap_max, heap_last);
    rss_max = std::max(rss_max, rss_last);
    const auto kind = static_cast<Fault>(runs % kFaultKinds);
    const auto when = static_cast<When>((runs / kFaultKinds) % kWhens);
    KindStats& ks = stats[static_cast<std::size_t>(kind)];
    KindStats& ps = phase_stats[static_cast<std::size_t>(when)];
    // Recovery: a new boot (fault reset, NMT start), as a new ilcan-rt process does.
    co::SdoRunner boot(rig.controller(),
                       co::sim_clock(rig.network(), [&](std::int64_t) { rig.step_devices(); }));
    try {
      (void)rt::boot_devices(boot, cfg);
    } catch (const std::exception& e) {
      ++boot_failures;
      std::printf("run %llu (after %s): boot failed: %s\n",
                  static_cast<unsigned long long>(runs),
                  kFaultNames[(runs + kFaultKinds - 1) % kFaultKinds], e.what());
      break;
    }
    // Fault somewhere in the play: from 0.5 s to fault_every s after the start.
    std::uniform_int_distribution<std::uint64_t> when_dist(500, std::max<std::uint64_t>(fault_every, 600));
    const std::uint64_t play_at = when_dist(rng);
    // In the final hold: the table ends at play_at; else it goes on past the fault.
    const std::uint64_t samples = when == When::kHolding ? play_at : play_at + 3000;
    const control::Tables tables = move_from_here(cfg, m, ws, rig.physics()->plant().state(),
                                                  static_cast<std::size_t>(samples));
    FaultBus bus(rig.controller());
    rt::ControllerOptions co_opt;
    rt::Controller ctl(cfg, tables, bus, {}, co_opt);
    rt::TraceRecorder trace(trace_path, names, 1U << 16, rt::kLockstepEpochNs);
    ctl.exchange().set_frame_observer(&rt::TraceRecorder::observer, &trace);
    const std::int64_t t0 = rig.network().now_ns();
    ctl.activate(t0);
    rt::VirtualClock clock(t0);
    clock.set_listener(
        [](void* c, std::int64_t, std::int64_t to) noexcept {
          static_cast<sim::DeviceRig*>(c)->run_until(to);
        },
        &rig);
    rt::RunnerOptions ropt;
    ropt.period_ns = period_ns;
    ropt.first_deadline_ns = t0 + period_ns;
    ropt.max_cycles = play_at + 20'000;
    ropt.drain_every = 64;
    rt::Runner runner(ctl, clock, ropt, nullptr, &trace);
    RunState st;
    st.rig = &rig;
    st.bus = &bus;
    st.ctl = &ctl;
    st.cfg = &cfg;
    st.fault = kind;
    st.when = when;
    st.joint = static_cast<std::size_t>(rng() % cfg.joints.size());
    st.fault_cycle = co_opt.settle_cycles + play_at;  // counted from activation; play comes later
    switch (when) {  // which cycle of the target phase, drawn within its shortest length
      case When::kEnabling:  // it lasts a few cycles (the figure is printed at the end)
        st.in_phase_at = 1 + static_cast<std::uint32_t>(rng() % 12);
        break;
      case When::kSettling:
        st.in_phase_at = 1 + static_cast<std::uint32_t>(rng() % (co_opt.settle_cycles - 1));
        break;
      case When::kHolding:
        st.in_phase_at = 1 + static_cast<std::uint32_t>(rng() % (co_opt.final_hold_cycles - 1));
        break;
      case When::kHalting:
        st.in_phase_at = 1 + static_cast<std::uint32_t>(rng() % (co_opt.halt_cycles - 1));
        break;
      case When::kPlaying: break;
    }
    runner.set_hook(&hook, &st);

    const std::uint64_t a0 = test::allocations_so_far();
    test::count_allocations(true);
    std::uint64_t n = 0;
    while (runner.step()) {
      ++n;
      if (st.master_dead) break;
    }
    if (st.master_dead) {
      // Nobody talks to the drives any more: they must stop on their own.
      std::int64_t t = rig.network().now_ns();
      for (int i = 0; i < 3000 && st.disabled_ns < 0; ++i) {
        t += period_ns;
        rig.run_until(t);
        if (all_out_of_operation(rig)) st.disabled_ns = t;
      }
    } else {
      // The run is over: the robot stands (brakes), the rig goes on for 100 ms. Drives the
      // controller can no longer reach (a bus lost to bus-off) stop on their own in this time.
      std::int64_t t = rig.network().now_ns();
      for (int i = 0; i < 100; ++i) {
        t += period_ns;
        rig.run_until(t);
        if (st.injected && st.disabled_ns < 0 && all_out_of_operation(rig)) st.disabled_ns = t;
      }
    }
    test::count_allocations(false);
    loop_allocs += test::allocations_so_far() - a0;
    cycles += n;
    trace.close();
    trace_dropped += trace.dropped();
    trace_written += trace.written();

    const rt::StopCause cause = ctl.reason().cause;
    if (when != When::kEnabling) {
      enabling_min = std::min(enabling_min, st.enabling_cycles);
      enabling_max = std::max(enabling_max, st.enabling_cycles);
    }
    // A lost heartbeat is noticed after the consumer time (300 ms); the final hold lasts 300
    // cycles, so a loss late in the hold can come after the normal end, which disables every
    // drive anyway: counted as "ended first", not as a missed stop (only for this kind).
    const bool ended_first = st.injected && kind == Fault::kHeartbeat &&
                             when == When::kHolding && cause == rt::StopCause::kNone &&
                             ctl.completed();
    const bool not_stopped =
        !ended_first &&
        (!st.injected || (kind != Fault::kMasterDies && cause == rt::StopCause::kNone));
    const bool left_enabled = !all_out_of_operation(rig);
    for (KindStats* k : {&ks, &ps}) {
      ++k->runs;
      k->not_stopped += not_stopped ? 1 : 0;
      k->left_enabled += left_enabled ? 1 : 0;
      k->ended_first += ended_first ? 1 : 0;
      if (kind != Fault::kMasterDies) ++k->causes[static_cast<std::size_t>(cause) % 64];
      if (st.disabled_ns >= 0 && st.fault_ns >= 0)
        k->reaction_ms.push_back(static_cast<double>(st.disabled_ns - st.fault_ns) * 1e-6);
    }
    if (st.disabled_ns >= 0 && st.fault_ns >= 0) {
      double& w = worst_ms[static_cast<std::size_t>(kind)][static_cast<std::size_t>(when)];
      w = std::max(w, static_cast<double>(st.disabled_ns - st.fault_ns) * 1e-6);
    }
    if (not_stopped || left_enabled || st.disabled_ns < 0)
      std::printf("run %llu: %s while %s: %s%s%s\n", static_cast<unsigned long long>(runs),
                  kFaultNames[static_cast<std::size_t>(kind)],
                  kWhenNames[static_cast<std::size_t>(when)],
                  st.injected ? "" : "the phase never came (no fault injected); ",
                  not_stopped ? "no stop for it; " : "",
                  left_enabled ? "a drive is still in operation enabled" : "");

    // Undo the fault: the drive is repaired before the next run.
    sim::DriveEmulator& d = rig.drive(st.joint);
    d.comm_faults() = sim::CommFaults{};
    d.set_main_voltage(true);
    d.set_power(true);
    if (kind == Fault::kEmcyWarning) d.clear_emcy(0x4210);
    rig.run_until(rig.network().now_ns() + 20'000'000);

    ++runs;
    const double sim_s = static_cast<double>(rig.network().now_ns() - start_ns) * 1e-9;
    if (sim_s >= next_report_s) {
      const double wall_s =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
      std::printf("  %5.0f s simulated in %6.1f s (%.0fx real time): %llu runs, heap %llu B, "
                  "RSS %.1f MiB\n",
                  sim_s, wall_s, sim_s / wall_s, static_cast<unsigned long long>(runs),
                  static_cast<unsigned long long>(heap_last),
                  static_cast<double>(rss_last) / 1048576.0);
      std::fflush(stdout);
      next_report_s += 600.0;
    }
  }

  const double sim_s = static_cast<double>(rig.network().now_ns() - start_ns) * 1e-9;
  const double wall_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  bool ok = boot_failures == 0;
  const auto row = [&](const char* name, const KindStats& ks, bool drives_alone) {
    std::string causes;
    for (std::size_t c = 0; c < ks.causes.size(); ++c) {
      if (ks.causes[c] == 0) continue;
      if (!causes.empty()) causes += ", ";
      causes += std::string(rt::to_string(static_cast<rt::StopCause>(c))) + " " +
                std::to_string(ks.causes[c]);
    }
    if (drives_alone) causes = "(no controller: the drives alone)";
    std::printf("%-14s %5llu %6llu %8llu %8llu %10.1f %10.1f  %s\n", name,
                static_cast<unsigned long long>(ks.runs),
                static_cast<unsigned long long>(ks.ended_first),
                static_cast<unsigned long long>(ks.not_stopped),
                static_cast<unsigned long long>(ks.left_enabled), percentile(ks.reaction_ms, 0.5),
                percentile(ks.reaction_ms, 1.0), causes.c_str());
    ok = ok && ks.not_stopped == 0 && ks.left_enabled == 0 && ks.reaction_ms.size() == ks.runs;
  };
  std::printf("\n%-14s %5s %6s %8s %8s %10s %10s  %s\n", "fault", "runs", "ended", "no-stop", "enabled",
              "p50 [ms]", "max [ms]", "stop causes (times: fault to all drives out of operation)");
  for (std::size_t k = 0; k < kFaultKinds; ++k)
    row(kFaultNames[k], stats[k], static_cast<Fault>(k) == Fault::kMasterDies);
  std::printf("\n%-14s %5s %6s %8s %8s %10s %10s  %s\n", "while", "runs", "ended", "no-stop", "enabled",
              "p50 [ms]", "max [ms]", "stop causes (master-dies runs not counted)");
  for (std::size_t w = 0; w < kWhens; ++w) row(kWhenNames[w], phase_stats[w], false);
  std::printf("\nlongest time from the fault to every drive out of operation enabled [ms]\n%-14s",
              "fault");
  for (const char* w : kWhenNames) std::printf(" %9s", w);
  std::printf("\n");
  for (std::size_t k = 0; k < kFaultKinds; ++k) {
    std::printf("%-14s", kFaultNames[k]);
    for (std::size_t w = 0; w < kWhens; ++w) std::printf(" %9.1f", worst_ms[k][w]);
    std::printf("\n");
  }
  std::uint64_t rx_dropped = 0;
  for (std::size_t i = 0; i < rig.controller().interface_count(); ++i)
    rx_dropped += rig.controller().counters(i).rx_dropped;
  const auto heap_growth = static_cast<long long>(heap_last) - static_cast<long long>(heap_first);
  const auto rss_growth = static_cast<long long>(rss_last) - static_cast<long long>(rss_first);
  std::printf("\n%.0f s simulated in %.1f s wall (%.0fx real time), %llu runs, %llu cycles, "
              "boot failures %llu\n",
              sim_s, wall_s, sim_s / wall_s, static_cast<unsigned long long>(runs),
              static_cast<unsigned long long>(cycles),
              static_cast<unsigned long long>(boot_failures));
  std::printf("enabling (switch on to operation enabled, every drive) took %u..%u cycles\n",
              enabling_min, enabling_max);
  std::printf("allocations in the cyclic loop: %llu (%s)\n",
              static_cast<unsigned long long>(loop_allocs),
              test::counts_malloc() ? "operator new + malloc/calloc/realloc"
                                    : "operator new only: sanitizer build");
  std::printf("heap in use before run %zu: %llu B, before the last: %llu B (growth %lld B, max "
              "%llu B)\n",
              2 * kFaultKinds, static_cast<unsigned long long>(heap_first),
              static_cast<unsigned long long>(heap_last), heap_growth,
              static_cast<unsigned long long>(heap_max));
  std::printf("RSS before run %zu: %.2f MiB, before the last: %.2f MiB (growth %lld KiB, max "
              "%.2f MiB)\n",
              2 * kFaultKinds, static_cast<double>(rss_first) / 1048576.0,
              static_cast<double>(rss_last) / 1048576.0, rss_growth / 1024,
              static_cast<double>(rss_max) / 1048576.0);
  std::printf("frames traced %llu, lost by the trace recorder %llu, dropped by the controller's "
              "receive ring %llu\n",
              static_cast<unsigned long long>(trace_written),
              static_cast<unsigned long long>(trace_dropped),
              static_cast<unsigned long long>(rx_dropped));
  ok = ok && runs > kFaultKinds && loop_allocs == 0 && heap_growth <= 0 && trace_dropped == 0 &&
       rx_dropped == 0;
  std::printf("%s\n", ok ? "soak: ok" : "soak: FAILED (see above)");
  return ok ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) {
  // glibc's per-thread cache keeps freed chunks counted as in use (mallinfo2), so without a leak
  // the heap in use still moved by a few hundred bytes between runs (+784 B once in 1079 runs);
  // with the cache off the figure is exact. Set in the environment, then run again.
  if (std::getenv("ILCAN_SOAK_TCACHE_OFF") == nullptr) {
    const char* t = std::getenv("GLIBC_TUNABLES");
    const std::string tunables =
        (t != nullptr && *t != '\0' ? std::string(t) + ":" : std::string()) +
        "glibc.malloc.tcache_count=0";
    ::setenv("GLIBC_TUNABLES", tunables.c_str(), 1);
    ::setenv("ILCAN_SOAK_TCACHE_OFF", "1", 1);
    ::execv("/proc/self/exe", argv);
    std::perror("ilcan_soak: execv /proc/self/exe (measuring with glibc's tcache on)");
  }
  const Options opt = parse(argc, argv);
  try {
    return soak(opt);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "ilcan_soak: %s\n", e.what());
    return 1;
  }
}
