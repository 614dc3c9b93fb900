// ilcan sim — the virtual robot in real time on SocketCAN (vcan or a real bus): every device on
// its own socket, so the controller (ilcan-rt, another process) meets them like real nodes.
//
//   six CiA 402 drive emulators (drive_emulator.hpp), each on its configured bus, and the IMU
//   node on its bus; one RobotPhysics (robot_physics.hpp): the elastic plant whose PlantMotors
//   the drives turn and whose IMU source the IMU node samples, stepped once per SYNC.
//   A loop at ~100 µs on CLOCK_MONOTONIC with absolute sleeps steps every device at the
//   monotonic time, then physics.update(drives, imu). SIGINT/SIGTERM (or --duration) end it;
//   the tracker CSV is written then.
//
// Catch-up after a stall (this process not scheduled for tens or hundreds of ms: a backlog of
// SYNCs and RPDOs waits in the sockets): a device handles one SYNC per step and keeps the rest
// buffered (canopen_device.hpp), and no device handles a SYNC more than one ahead of the
// slowest device, so the loop steps devices and plant again at once, without sleeping, while
// frames wait: every SYNC of the backlog is answered with the state of its own period and the
// plant steps once per SYNC with that SYNC's torques — the robot sees the controller's commands
// late, as after a real delay, but in order and each for one period. (Before, one step answered
// the whole backlog with one stale state and then stepped the plant N periods with the last
// torque: a position jump that made the controller's derivative kick.) A hold is lifted when
// the slowest device saw no SYNC for 10 control periods (it lost one: a socket overflow).
//
// --start-from T.csv starts the robot at rest at the first posture of a tables file instead of
// home: the motor angles equal its first reference q̄_md(0) (what ilcan-rt compares before it
// enables), the load posture is the one whose spring deflection holds gravity there
// (sim::set_equilibrium_at_motor, with the true robot's parameters).
//
// --write-table makes the tables file of a gravity-compensated joint move from the start
// posture instead (the nominal model's G(q), reference N (q + K⁻¹ G), feedforward G/N), for a
// first run or a test; it opens no bus.
#if defined(ILCAN_HAVE_SIM)
#include <poll.h>
#include <signal.h>
#include <time.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cerrno>
#include <cinttypes>
#include <cstdint>
#include <cmath>
#include <cstdio>
#include <memory>
#include <numbers>
#include <optional>
#include <string>
#include <tuple>
#include <vector>

#include "commands.hpp"
#include "ilcan/config/robot_config.hpp"
#include "ilcan/control/tables.hpp"
#include "ilcan/drivers/canopen.hpp"
#include "ilcan/drivers/socketcan_bus.hpp"
#include "ilcan/model/dynamics.hpp"
#include "ilcan/model/kinematics.hpp"
#include "ilcan/model/robot_model.hpp"
#include "ilcan/rt/rt_setup.hpp"
#include "ilcan/sim/drive_emulator.hpp"
#include "ilcan/sim/imu_node.hpp"
#include "ilcan/sim/robot_physics.hpp"
#include "ilcan/sim/sensors.hpp"

namespace ilcan::app {
namespace {

std::atomic<int> g_sim_signal{0};
extern "C" void on_sim_signal(int sig) { g_sim_signal.store(sig, std::memory_order_relaxed); }

std::int64_t mono_ns() noexcept {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

void sleep_until_ns(std::int64_t t) noexcept {
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(t / 1'000'000'000);
  ts.tv_nsec = static_cast<long>(t % 1'000'000'000);
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
    if (g_sim_signal.load(std::memory_order_relaxed) != 0) return;
  }
}

struct SimOptions {
  std::string config_path;
  std::vector<std::string> bus;
  std::uint64_t seed = 1;
  double mismatch = 1.0;
  std::string realism = "real";  // issue 17: the realistic robot, as `ilcan experiment`
  RealismEffectFlags effects;
  std::string tracker_path;
  double duration_s = 0;
  std::vector<double> start_deg;
  std::string start_from;  // tables file: start at rest at its first posture
  std::int64_t step_us = 100;
  std::optional<std::uint64_t> noise_seed;
  int priority = 0;  // SCHED_FIFO priority of the loop (0 = leave the policy alone)
  int cpu = -1;      // CPU to pin the loop to (-1 = none)
  std::int64_t rx_settle_us = 0;  // wait this long after frames first appear before stepping
  std::string table_path;
  double table_s = 2.0;
  double move_deg = 3.0;
  double move_s = 0.8;
  bool all_frames = false;
};

model::JointVector start_posture(const SimOptions& o) {
  if (o.start_deg.empty()) return sim::home_posture();
  if (o.start_deg.size() != static_cast<std::size_t>(model::kJoints))
    throw UserError("--start: expected " + std::to_string(model::kJoints) +
                    " joint angles [deg], found " + std::to_string(o.start_deg.size()));
  model::JointVector q;
  for (int j = 0; j < model::kJoints; ++j)
    q(j) = o.start_deg[static_cast<std::size_t>(j)] * std::numbers::pi / 180.0;
  return q;
}

// The motor-side reference of sample 0 of the --start-from tables [rad], per joint.
model::JointVector first_reference(const SimOptions& o, const config::RobotConfig& cfg) {
  control::Tables t;
  try {
    t = control::read_tables(o.start_from);
  } catch (const control::TablesError& e) {
    throw UserError("--start-from: " + std::string(e.what()));
  }
  try {
    control::check_tables(t, cfg);
  } catch (const control::TablesError& e) {
    throw UserError("--start-from " + o.start_from + ": the tables do not match the robot "
                    "configuration " + o.config_path + ":\n" + e.what());
  }
  if (t.header.samples == 0)
    throw UserError("--start-from " + o.start_from + ": expected at least 1 sample, found 0");
  model::JointVector q_m;
  for (int j = 0; j < model::kJoints; ++j)
    q_m(j) = t.reference_rad[t.at(0, static_cast<std::size_t>(j))];
  return q_m;
}

// The joint move: q(t) = q0 + a·(1 − cos(π t/T_m))/2 on every joint over T_m, then rest.
int write_table(const SimOptions& o, const config::RobotConfig& cfg) {
  const double T = static_cast<double>(cfg.control_period_us) * 1e-6;
  if (!(o.table_s > 0) || !(o.move_s > 0)) throw UserError("--table-s and --move-s must be > 0");
  control::TablesHeader h;
  h.robot = cfg.robot;
  h.trajectory = "joint-move";
  h.sample_period_s = T;
  h.joints = cfg.joints.size();
  h.samples = static_cast<std::size_t>(std::llround(o.table_s / T));
  control::Tables t = control::Tables::zeros(h);
  const model::RobotModel m = model::RobotModel::from_config(cfg);
  model::ModelWorkspace ws(m);
  const model::JointVector q0 = start_posture(o);
  const double a = o.move_deg * std::numbers::pi / 180.0;
  for (std::size_t k = 0; k < h.samples; ++k) {
    const double ts = std::min(static_cast<double>(k) * T, o.move_s);
    const double s = 0.5 * (1.0 - std::cos(std::numbers::pi * ts / o.move_s));
    const model::JointVector q = q0 + model::JointVector::Constant(a * s);
    const model::JointVector G = model::gravity_torque(m, ws, q);
    for (std::size_t i = 0; i < h.joints; ++i) {
      const auto& jc = cfg.joints[i];
      const int ii = static_cast<int>(i);
      t.reference_rad[t.at(k, i)] = jc.gear_ratio * (q(ii) + G(ii) / jc.elastic.stiffness);
      t.feedforward_Nm[t.at(k, i)] = G(ii) / jc.gear_ratio;
    }
  }
  control::check_tables(t, cfg);
  control::write_tables(o.table_path, t);
  // Copies: translation() of the returned temporary is a view into it.
  const model::Vector3d p0 = model::pose_WE(m, ws, q0).translation();
  const model::Vector3d p1 =
      model::pose_WE(m, ws, q0 + model::JointVector::Constant(a)).translation();
  std::printf(
      "wrote %s: %zu samples (%.3f s), every joint +%.2f deg over %.3f s from the start posture; "
      "TCP (%.4f, %.4f, %.4f) -> (%.4f, %.4f, %.4f) m\n",
      o.table_path.c_str(), h.samples, static_cast<double>(h.samples) * T, o.move_deg, o.move_s,
      p0.x(), p0.y(), p0.z(), p1.x(), p1.y(), p1.z());
  return 0;
}

int run_sim(const SimOptions& o) {
  const config::RobotConfig cfg = config::load_robot_config(o.config_path);
  if (!o.table_path.empty()) return write_table(o, cfg);
  if (cfg.joints.size() != static_cast<std::size_t>(model::kJoints))
    throw UserError("ilcan sim drives a " + std::to_string(model::kJoints) +
                    "-joint robot; the configuration has " + std::to_string(cfg.joints.size()));
  if (!o.bus.empty() && o.bus.size() != cfg.buses.size())
    throw UserError("--bus names " + std::to_string(o.bus.size()) +
                    " interface(s), the configuration has " + std::to_string(cfg.buses.size()) +
                    " bus(es)");
  if (o.step_us <= 0) throw UserError("--step-us must be > 0");
  std::vector<std::string> ifaces;
  for (std::size_t b = 0; b < cfg.buses.size(); ++b)
    ifaces.push_back(o.bus.empty() ? cfg.buses[b].interface : o.bus[b]);

  const double rate_hz = 1e6 / static_cast<double>(cfg.control_period_us);
  sim::PhysicsOptions po;
  po.seed = o.seed;
  po.mismatch_scale = o.mismatch;
  po.realism = sim::parse_realism(o.realism);
  po.realism_off = o.effects.effects_off("sim");
  po.noise_seed = o.noise_seed;
  if (o.start_from.empty())
    po.initial_q_l = start_posture(o);
  else
    po.initial_q_m = first_reference(o, cfg);
  po.tracker.capacity =
      static_cast<std::size_t>((o.duration_s > 0 ? o.duration_s : 600.0) * rate_hz) + 16;
  sim::RobotPhysics physics(cfg, po);
  if (po.initial_q_m) {
    const model::JointVector& q_m = physics.plant().state().q_m;
    std::printf("sim: start at rest at the first posture of %s: motor q [rad]",
                o.start_from.c_str());
    for (int j = 0; j < model::kJoints; ++j) std::printf(" %.6f", q_m(j));
    std::printf(" (max |q_m - reference(0)| %.1e rad)\n",
                (q_m - *po.initial_q_m).cwiseAbs().maxCoeff());
  }

  // One socket per device: the devices see each other's frames as real nodes do.
  std::vector<std::unique_ptr<drivers::SocketCanBus>> sockets;
  std::vector<std::unique_ptr<sim::DriveEmulator>> drives;
  std::vector<sim::DriveEmulator*> drive_ptrs;
  // Acceptance filters, as a real node's CAN controller has: NMT, SYNC, its own RPDOs and SDO
  // requests, every heartbeat (a consumer may watch any node). The bus still carries all.
  auto node_filters = [&](std::uint8_t node) {
    std::vector<drivers::IdFilter> f;
    if (o.all_frames) return f;
    f.push_back({0x000, 0x7FF});
    f.push_back({0x080, 0x7FF});
    for (std::uint32_t base : {0x200U, 0x300U, 0x400U, 0x500U, 0x600U})
      f.push_back({base + node, 0x7FF});
    f.push_back({0x700, 0x780});
    return f;
  };
  auto open = [&](const std::string& iface, std::uint8_t node) -> drivers::SocketCanBus& {
    drivers::SocketCanOptions so;
    so.interfaces = {iface};
    so.filters = node_filters(node);
    so.error_mask = 0;  // the emulated devices do not look at error frames
    so.rcvbuf_bytes = 1 << 20;
    sockets.push_back(std::make_unique<drivers::SocketCanBus>(so));
    return *sockets.back();
  };
  for (std::size_t j = 0; j < cfg.joints.size(); ++j) {
    const auto& jc = cfg.joints[j];
    const std::size_t b = cfg.bus_index(jc.bus);
    sim::DriveConfig dc;
    dc.node_id = jc.node;
    dc.counts_per_rev = jc.encoder_counts;
    dc.rated_torque_mNm = static_cast<std::uint32_t>(std::lround(jc.rated_torque_Nm * 1000.0));
    std::tie(dc.gear_motor_revs, dc.gear_shaft_revs) = sim::gear_ratio_revolutions(jc.gear_ratio);
    dc.max_torque = static_cast<std::uint16_t>(
        std::clamp(std::lround(1000.0 * jc.limits.torque_Nm / jc.rated_torque_Nm), 1L, 65535L));
    drives.push_back(std::make_unique<sim::DriveEmulator>(open(ifaces[b], jc.node), dc, physics.motor(j)));
    drive_ptrs.push_back(drives.back().get());
    std::printf("sim: drive %-4s node %3u on %s (bus %s), gear %.0f, %u counts/rev\n",
                jc.name.c_str(), jc.node, ifaces[b].c_str(), jc.bus.c_str(), jc.gear_ratio,
                jc.encoder_counts);
  }
  std::unique_ptr<sim::ImuNode> imu;
  if (cfg.imu) {
    const std::size_t b = cfg.bus_index(cfg.imu->bus);
    sim::ImuConfig ic;
    ic.node_id = cfg.imu->node;
    ic.accel_scale_mg = cfg.imu->accel_lsb_mps2 / 9.80665e-3;
    ic.gyro_scale_dps = cfg.imu->gyro_lsb_rad_s * 180.0 / std::numbers::pi;
    imu = std::make_unique<sim::ImuNode>(open(ifaces[b], ic.node_id), ic, physics.imu_source());
    std::printf("sim: imu       node %3u on %s (bus %s)\n", ic.node_id, ifaces[b].c_str(),
                cfg.imu->bus.c_str());
  }
  std::printf("sim: seed %" PRIu64 ", mismatch %.2f, start q [deg]", o.seed, o.mismatch);
  for (int j = 0; j < model::kJoints; ++j)
    std::printf(" %.2f", physics.plant().state().q_l(j) * 180.0 / std::numbers::pi);
  std::printf("; stepping every %" PRId64 " us; the plant steps once per SYNC (%.0f Hz)\n",
              o.step_us, rate_hz);
  std::printf("sim: running%s; SIGINT/SIGTERM to stop\n",
              o.duration_s > 0 ? (" for " + std::to_string(o.duration_s) + " s").c_str() : "");
  std::fflush(stdout);

  // Real drives never wait for the controller's CPU: with --priority (and --cpu, the
  // controller's), the virtual robot answers each SYNC before the controller runs again.
  if (o.priority > 0) {
    const rt::SetupResult r = rt::set_sched_fifo(o.priority);
    std::printf("sim: SCHED_FIFO %d: %s\n", o.priority, r.message.c_str());
  }
  if (o.cpu >= 0) {
    const rt::SetupResult r = rt::set_cpu_affinity(o.cpu);
    std::printf("sim: CPU %d: %s\n", o.cpu, r.message.c_str());
    if (!r.ok && !r.warning()) throw UserError("--cpu " + std::to_string(o.cpu) + ": " + r.message);
  }
  std::fflush(stdout);

  struct sigaction sa {};
  sa.sa_handler = on_sim_signal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);

  std::vector<pollfd> pfds;
  for (const auto& sk : sockets) pfds.push_back({sk->fd(0), POLLIN, 0});
  const std::int64_t step_ns = o.step_us * 1000;
  const std::int64_t t0 = mono_ns();
  const std::int64_t t_end =
      o.duration_s > 0 ? t0 + static_cast<std::int64_t>(o.duration_s * 1e9) : INT64_MAX;
  std::int64_t next = t0;
  std::int64_t next_status = t0 + 1'000'000'000;
  std::uint64_t steps = 0, late = 0, catchup_steps = 0, hold_lifts = 0;
  std::int64_t max_late_ns = 0;
  std::uint64_t max_catchup = 0;  // most steps back to back after one wake-up
  auto min_syncs = [&] {
    std::uint64_t s = UINT64_MAX;
    for (const auto* d : drive_ptrs) s = std::min(s, d->device().stats().syncs);
    if (imu) s = std::min(s, imu->device().stats().syncs);
    return s;
  };
  std::vector<sim::CanopenDevice*> devices;
  for (auto* d : drive_ptrs) devices.push_back(&d->device());
  if (imu) devices.push_back(&imu->device());
  auto handled = [&] {  // frames handled so far, all devices
    std::uint64_t n = 0;
    for (const auto* d : devices) n += d->stats().rx_frames;
    return n;
  };
  auto buffered = [&] {
    for (const auto* d : devices)
      if (d->rx_buffered()) return true;
    return false;
  };
  const std::int64_t settle_ns = o.rx_settle_us * 1000;
  const std::int64_t hold_ns = 10 * static_cast<std::int64_t>(cfg.control_period_us) * 1000;
  std::uint64_t last_min = 0;
  std::int64_t held_since_ns = -1;  // since when a device holds frames while the min stands
  while (g_sim_signal.load(std::memory_order_relaxed) == 0) {
    next += step_ns;
    std::int64_t now = mono_ns();
    if (now < next) {
      sleep_until_ns(next);
      now = mono_ns();
    } else {
      ++late;  // behind: no burst of catch-up steps, one step at the time it is now
      max_late_ns = std::max(max_late_ns, now - next);
      next = now;
    }
    // Step the devices when a frame waits or a device timer is due (one poll() instead of a
    // receive per socket: the step grid stays, idle steps cost one system call).
    const bool heard = ::poll(pfds.data(), static_cast<nfds_t>(pfds.size()), 0) > 0;
    if (heard && settle_ns > 0 && !buffered()) {
      // Let the sender finish its burst (a controller on this CPU below us: its RPDOs and the
      // SYNCs of every bus) before answering: the SYNCs of one cycle stay together on the buses.
      sleep_until_ns(now + settle_ns);
      now = mono_ns();
    }
    bool due = heard || buffered();
    for (const auto* d : drive_ptrs) due = due || d->next_wakeup_ns() <= now;
    if (imu) due = due || imu->next_wakeup_ns() <= now;
    // Steps back to back while frames wait and the last step handled some (file comment).
    for (std::uint64_t burst = 0; due; ++burst) {
      const std::uint64_t m = min_syncs();
      if (m != last_min) {
        last_min = m;
        held_since_ns = -1;
      }
      const bool lift = held_since_ns >= 0 && now - held_since_ns > hold_ns;
      if (lift) ++hold_lifts;
      for (auto* d : devices) d->set_sync_limit(lift ? UINT64_MAX : m + 1);
      const std::uint64_t before = handled();
      for (auto* d : drive_ptrs) d->step(now);
      if (imu) imu->step(now);
      physics.update(drive_ptrs, imu.get());
      ++steps;
      max_catchup = std::max(max_catchup, burst);
      const bool progress = handled() != before;
      const bool waiting = buffered();
      due = progress && (waiting || ::poll(pfds.data(), static_cast<nfds_t>(pfds.size()), 0) > 0);
      if (due) {
        ++catchup_steps;
        now = mono_ns();
      } else if (!waiting) {
        held_since_ns = -1;
      } else if (held_since_ns < 0) {
        held_since_ns = now;
      }
    }
    if (now >= t_end) break;
    if (now >= next_status) {
      next_status += 1'000'000'000;
      const auto& q = physics.plant().state().q_l;
      std::printf("sim: %.0f s SYNCs %" PRIu64 " plant steps %" PRIu64 " late steps %" PRIu64
                  " | q [deg] %.2f %.2f %.2f %.2f %.2f %.2f | drives",
                  static_cast<double>(now - t0) * 1e-9, min_syncs(), physics.steps(), late,
                  q(0) * 180 / std::numbers::pi, q(1) * 180 / std::numbers::pi,
                  q(2) * 180 / std::numbers::pi, q(3) * 180 / std::numbers::pi,
                  q(4) * 180 / std::numbers::pi, q(5) * 180 / std::numbers::pi);
      for (const auto* d : drive_ptrs)
        std::printf(" %s", std::string(drivers::canopen::to_string(d->state())).c_str());
      std::printf("\n");
      std::fflush(stdout);
    }
  }
  const int sig = g_sim_signal.load();
  std::printf("sim: stopped (%s) after %.3f s: %" PRIu64 " device steps, %" PRIu64
              " late (max %.0f us), SYNCs %" PRIu64 ", plant steps %" PRIu64 "\n",
              sig != 0 ? ("signal " + std::to_string(sig)).c_str() : "duration",
              static_cast<double>(mono_ns() - t0) * 1e-9, steps, late,
              static_cast<double>(max_late_ns) / 1000.0, min_syncs(), physics.steps());
  std::printf("sim: catch-up: %" PRIu64 " steps back to back (at most %" PRIu64
              " after one wake-up), at most %" PRIu64
              " plant period(s) in one update, %" PRIu64 " hold(s) lifted\n",
              catchup_steps, max_catchup, physics.max_steps_per_update(), hold_lifts);
  for (std::size_t b = 0; b < sockets.size(); ++b) {
    const auto& k = sockets[b]->counters(0);
    if (k.rx_dropped + k.tx_enobufs + k.tx_eagain + k.os_errors > 0)
      std::printf("sim: socket %zu (%s): rx dropped %" PRIu64 ", tx ENOBUFS %" PRIu64
                  ", EAGAIN %" PRIu64 ", os errors %" PRIu64 "\n",
                  b, std::string(sockets[b]->interface_name(0)).c_str(), k.rx_dropped,
                  k.tx_enobufs, k.tx_eagain, k.os_errors);
  }
  if (!o.tracker_path.empty()) {
    sim::write_tracker_csv(o.tracker_path, physics.tracker().samples());
    std::printf("sim: tracker %zu samples -> %s\n", physics.tracker().samples().size(),
                o.tracker_path.c_str());
  }
  std::fflush(stdout);
  return 0;
}

}  // namespace

void add_sim_command(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "sim",
      "The virtual robot in real time on SocketCAN: six CiA 402 drive emulators and the IMU "
      "node, each on its own socket on its configured bus, bound to the elastic-joint plant "
      "(seeded mismatch from the nominal configuration), stepped every ~100 us on the monotonic "
      "clock; the plant advances once per SYNC. It starts at rest at home, at --start, or at "
      "the first posture of a tables file (--start-from). Run the controller (ilcan-rt) "
      "against it. "
      "SIGINT/SIGTERM stop it and write the tracker CSV. With --write-table it only writes a "
      "tables file (a gravity-compensated joint move from the start posture) and exits.");
  static SimOptions o;
  cmd->add_option("-c,--config", o.config_path, "robot configuration YAML")
      ->required()
      ->check(CLI::ExistingFile);
  cmd->add_option("--bus", o.bus,
                  "interfaces for the configured buses, in configuration order, comma "
                  "separated (e.g. vcan0,vcan1,vcan2); default: the configured interfaces")
      ->delimiter(',');
  cmd->add_option("--seed", o.seed, "selects the true robot and the sensor noise")
      ->capture_default_str();
  cmd->add_option("--mismatch", o.mismatch,
                  "true vs nominal parameters scale (0 = the nominal robot)")
      ->capture_default_str();
  cmd->add_option("--realism", o.realism,
                  "how real the virtual robot is: real (the default: backlash, stiction, an "
                  "ADIS16400-class IMU, kinematic errors), paper (the robot of the study before "
                  "issue 17) or ideal (the nominal robot up to --mismatch); README")
      ->capture_default_str()
      ->check(CLI::IsMember({"ideal", "paper", "real"}));
  o.effects.add_to(cmd);
  cmd->add_option("--tracker", o.tracker_path, "write the ground-truth TCP tracker CSV here");
  cmd->add_option("--noise-seed", o.noise_seed,
                  "selects the sensor noise draws alone (default: --seed); a study gives every "
                  "run its own");
  cmd->add_option("--duration", o.duration_s, "stop after S seconds (default: run until a signal)");
  auto* start = cmd->add_option("--start", o.start_deg,
                                "start posture q1,...,q6 [deg] at rest (default: home, q5 = -90)")
                    ->delimiter(',')
                    ->allow_extra_args(false);
  cmd->add_option("--start-from", o.start_from,
                  "start at rest at the first posture of this tables file instead (what "
                  "`ilcan tables init` or `ilcan learn` wrote for this configuration): the motor "
                  "angles equal its first motor-side reference q_md(0) (ilcan-rt checks them "
                  "before it enables), the load posture is solved so that the joint springs' "
                  "deflection holds the true robot's gravity there (a few fixed-point steps)")
      ->excludes(start);
  cmd->add_flag("--all-frames", o.all_frames,
               "devices receive every frame (no acceptance filters: NMT, SYNC, own RPDOs/SDO, "
               "heartbeats)");
  cmd->add_option("--step-us", o.step_us, "device step period [us]")->capture_default_str();
  cmd->add_option("--priority", o.priority,
                  "SCHED_FIFO priority of the sim loop (0 = leave it alone); above the "
                  "controller's, so that the virtual drives answer as real ones, never starved")
      ->capture_default_str();
  cmd->add_option("--cpu", o.cpu, "pin the sim loop to this CPU");
  cmd->add_option("--rx-settle-us", o.rx_settle_us,
                  "when frames appear after a quiet step, wait this long before handling them "
                  "(with --priority and a controller on the same CPU: it finishes sending its "
                  "cycle first, so the SYNCs of one cycle stay together on the buses)")
      ->capture_default_str();
  auto* write = cmd->add_option("--write-table", o.table_path,
                  "write a tables file instead of running: every joint moves by --move-deg "
                  "over --move-s from the start posture, then holds, --table-s in all");
  write->excludes("--start-from");
  cmd->add_option("--table-s", o.table_s, "length of the --write-table table [s]")
      ->capture_default_str();
  cmd->add_option("--move-deg", o.move_deg, "joint move of the --write-table table [deg]")
      ->capture_default_str();
  cmd->add_option("--move-s", o.move_s, "duration of the move [s]")->capture_default_str();
  cmd->callback([] {
    if (run_sim(o) != 0) throw UserError("sim failed");
  });
}

}  // namespace ilcan::app
#endif  // ILCAN_HAVE_SIM
