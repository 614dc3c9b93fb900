// Trace → samples (see trace_samples.hpp for the frame → sample rule), in four steps:
// classify (interfaces → buses; nodes → devices through the drivers' frame directory, the one
// frame vocabulary), place on the SYNC grid (pass 1 collects the SYNCs of every bus and matches
// them to the clock bus's, pass 2 places every PDO in its sample), defects, velocities.
#include "ilcan/estimation/trace_samples.hpp"

#include <sys/stat.h>

#include <algorithm>
#include <cerrno>
#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <numbers>

#include "ilcan/drivers/canopen.hpp"
#include "ilcan/drivers/frame_directory.hpp"
#include "ilcan/drivers/pdo.hpp"

namespace ilcan::estimation {

namespace co = drivers::canopen;

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr int kDevices = model::kJoints + 1;  // joints, then the IMU

// Per-sample presence bits (which frames were placed).
constexpr std::uint8_t kHaveTpdo1 = 0x01;
constexpr std::uint8_t kHaveTpdo2 = 0x02;
constexpr std::uint8_t kHaveRpdo1 = 0x04;

std::string hex_id(std::uint32_t id) {
  char b[16];
  std::snprintf(b, sizeof b, "0x%03X", id);
  return b;
}

std::string time_text(std::int64_t t_ns) {
  char b[48];
  const std::int64_t us = t_ns / 1000;
  std::snprintf(b, sizeof b, "%" PRId64 ".%06" PRId64, us / 1'000'000, us % 1'000'000);
  return b;
}

//! "line 123" or "entry 122" (0-based) when lines are unknown.
std::string where_text(std::size_t line, std::size_t entry) {
  return line != 0 ? "line " + std::to_string(line) : "entry " + std::to_string(entry);
}

std::string device_text(const TraceReport& r, int row) {
  if (row == kClockRow) return "SYNC";
  const DeviceCounts& d = r.devices[static_cast<std::size_t>(row)];
  const std::string who = row == kImuRow ? "IMU" : "joint " + d.name;
  return who + " (node " + std::to_string(d.node) + " on " + d.bus + ")";
}

std::string join(const std::vector<std::string>& v) {
  std::string s;
  for (std::size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + v[i];
  return s.empty() ? "(none)" : s;
}

std::string issue_text(const TraceReport& r, const TraceIssue& i) {
  std::string s = "sample " + std::to_string(i.sample) + " (t = " + time_text(i.t_ns) + " s, " +
                  where_text(i.line, i.entry) + "): " + device_text(r, i.row) + ": " +
                  describe_defects(i.defect, i.row == kImuRow);
  if (i.defect == kCounterJump) s += " (" + std::to_string(i.value) + " sample(s) skipped)";
  if (i.defect == kPeriodOff)
    s += " (period " + std::to_string(static_cast<double>(i.value) * 1e-6) + " ms)";
  if (i.defect == kDuplicate || i.defect == kMalformed) s += " (frame " + hex_id(i.id) + ")";
  return s;
}

//! Difference velocity of one joint row: backward where both neighbours exist, else forward.
void difference_velocity(const model::JointSeries& q, int row, double T, model::JointSeries& qd) {
  const Eigen::Index m = q.cols();
  for (Eigen::Index j = 0; j < m; ++j) {
    const double qj = q(row, j);
    double v = kNaN;
    if (!std::isnan(qj)) {
      if (j > 0 && !std::isnan(q(row, j - 1))) {
        v = (qj - q(row, j - 1)) / T;
      } else if (j + 1 < m && !std::isnan(q(row, j + 1))) {
        v = (q(row, j + 1) - qj) / T;
      }
    }
    qd(row, j) = v;
  }
}

//! True when column j has a defect bit (kDefectMask) in any row.
bool defective_col(const Eigen::Matrix<std::uint16_t, kDefectRows, Eigen::Dynamic>& def,
                   Eigen::Index j) {
  for (Eigen::Index row = 0; row < kDefectRows; ++row)
    if ((def(row, j) & kDefectMask) != 0) return true;
  return false;
}

}  // namespace

std::string describe_defects(std::uint16_t d, bool imu) {
  std::vector<std::string> v;
  if (d & kMissingFeedback) v.emplace_back(imu ? "TPDO1 (accelerometer) missing" : "TPDO1 missing");
  if (d & kMissingVelocity) v.emplace_back(imu ? "TPDO2 (gyroscope) missing" : "TPDO2 missing");
  if (d & kMissingCommand) v.emplace_back("RPDO1 (command) missing");
  if (d & kDuplicate) v.emplace_back("duplicated frame in one cycle");
  if (d & kCounterJump) v.emplace_back("sample counter jump");
  if (d & kMalformed) v.emplace_back("PDO of the wrong length");
  if (d & kMissingSync) v.emplace_back("SYNC missing on a bus");
  if (d & kPeriodOff) v.emplace_back("SYNC period off");
  if (d & kStraySync) v.emplace_back("stray SYNC");
  if (d & kInterpolated) v.emplace_back("interpolated");
  return v.empty() ? std::string("ok") : join(v);
}

std::vector<std::size_t> entry_lines(std::string_view text, std::size_t expected_entries) {
  std::vector<std::size_t> lines;
  lines.reserve(expected_entries);
  std::size_t line = 1;
  std::size_t pos = 0;
  while (pos < text.size()) {
    const std::size_t nl = text.find('\n', pos);
    const std::size_t end = nl == std::string_view::npos ? text.size() : nl;
    const std::string_view l = text.substr(pos, end - pos);
    if (!l.empty() && (l.front() == '(' || l.starts_with("DROPCOUNT"))) lines.push_back(line);
    if (nl == std::string_view::npos) break;
    pos = nl + 1;
    ++line;
  }
  if (lines.size() != expected_entries) lines.clear();
  return lines;
}

namespace {

// decode_trace in its steps: classify (interfaces → buses, nodes → devices: the drivers'
// frame directory), place on the SYNC grid (the SYNCs, then every PDO in its sample), defects
// (what is missing, late or wrong), velocities (unwrapped positions, TPDO2 or differences).

constexpr int kJ = model::kJoints;

//! One decode: the inputs, how interfaces and nodes map to buses and devices, and the
//! samples being built.
struct Decode {
  const config::RobotConfig& cfg;
  const TraceOptions& opts;
  std::span<const drivers::LogEntry> entries;
  std::span<const std::size_t> lines;
  std::size_t nb = 0;                     //!< configured buses
  std::int64_t period_ns = 0;             //!< wall-clock SYNC period (time_scale · T)
  std::vector<std::string> names;         //!< trace interface of each bus
  std::vector<std::size_t> bus_of_iface;  //!< log interface → bus (nb: none)
  std::vector<std::size_t> dev_bus;       //!< device row → bus
  std::size_t clock = 0;                  //!< the clock bus
  TraceSamples s;

  [[nodiscard]] std::size_t line_of(std::size_t e) const { return lines.empty() ? 0 : lines[e]; }
  [[nodiscard]] std::string at(std::size_t e) const {
    return where_text(line_of(e), e) + " (t = " + time_text(entries[e].t_ns()) + " s)";
  }
  //! Device row d is configured (the IMU row only with an IMU).
  [[nodiscard]] bool configured(int d) const { return d != kImuRow || cfg.imu.has_value(); }
  void push_issue(std::size_t j, int row, std::uint16_t defect, std::size_t e,
                  std::int64_t value = 0) {
    TraceReport& r = s.report;
    ++r.issues_total;
    if (r.issues.size() >= opts.max_issues) return;
    TraceIssue i;
    i.sample = j;
    i.row = row;
    i.defect = defect;
    i.entry = e;
    i.line = line_of(e);
    i.t_ns = entries[e].t_ns();
    i.id = entries[e].frame.id;
    i.value = value;
    r.issues.push_back(i);
  }
  void flag(std::size_t j, int row, std::uint16_t defect) {
    s.defects(row, static_cast<Eigen::Index>(j)) |= defect;
  }
};

//! The SYNC grid: which SYNC of which bus is which sample.
struct SyncGrid {
  std::vector<std::vector<std::uint32_t>> syncs;          //!< per bus: entries of its SYNCs
  std::vector<std::vector<std::int64_t>> sample_of_sync;  //!< per bus: SYNC k → sample or -1
  std::vector<std::vector<bool>> hit;  //!< per bus but the clock: sample j has its SYNC
};

//! What placing the PDOs leaves for the defect and velocity steps.
struct Placed {
  Eigen::Matrix<std::int32_t, kJ, Eigen::Dynamic> pos;       //!< raw TPDO1 positions
  Eigen::Matrix<std::int32_t, kJ, Eigen::Dynamic> vel;       //!< raw TPDO2 velocities
  Eigen::Matrix<std::uint8_t, kDevices, Eigen::Dynamic> have;  //!< kHave* bits
  std::vector<std::uint16_t> gyro_counter;                   //!< IMU TPDO2 counter
};

void check_arguments(const config::RobotConfig& cfg, const drivers::CandumpLog& log,
                     const TraceOptions& opts, std::span<const std::size_t> lines) {
  if (cfg.joints.size() != static_cast<std::size_t>(kJ))
    throw std::invalid_argument("decode_trace: the sample grid has " + std::to_string(kJ) +
                                " joints, configuration " + cfg.source + " has " +
                                std::to_string(cfg.joints.size()));
  if (cfg.buses.empty())
    throw std::invalid_argument("decode_trace: configuration " + cfg.source + " has no bus");
  if (!opts.bus_interfaces.empty() && opts.bus_interfaces.size() != cfg.buses.size())
    throw std::invalid_argument("decode_trace: " + std::to_string(opts.bus_interfaces.size()) +
                                " interface name(s) given for the " +
                                std::to_string(cfg.buses.size()) + " bus(es) of " + cfg.source);
  if (!lines.empty() && lines.size() != log.entries.size())
    throw std::invalid_argument("decode_trace: " + std::to_string(lines.size()) +
                                " line numbers for " + std::to_string(log.entries.size()) +
                                " entries");
  if (opts.time_scale < 1)
    throw std::invalid_argument("decode_trace: time scale " + std::to_string(opts.time_scale) +
                                ", expected >= 1");
}

// --- classify -------------------------------------------------------------------------------

//! Trace interfaces → configured buses; every configured bus must be in the trace.
void map_interfaces(Decode& d, const drivers::CandumpLog& log) {
  const auto& cfg = d.cfg;
  for (std::size_t b = 0; b < d.nb; ++b)
    d.names.push_back(d.opts.bus_interfaces.empty() ? cfg.buses[b].interface
                                                    : d.opts.bus_interfaces[b]);
  d.bus_of_iface = drivers::buses_of_interfaces(log.interfaces, d.names);
  std::vector<std::string> missing;
  for (std::size_t b = 0; b < d.nb; ++b)
    if (std::find(log.interfaces.begin(), log.interfaces.end(), d.names[b]) ==
        log.interfaces.end())
      missing.push_back("'" + d.names[b] + "' (bus " + cfg.buses[b].name + ")");
  if (!missing.empty()) {
    const bool none = missing.size() == d.nb;
    throw TraceError(
        std::string("trace: ") +
        (none ? "none of the interfaces of configuration " : "interface(s) of configuration ") +
        cfg.source + " " + join(missing) + (none ? " is" : " not") + " in the trace, which has " +
        join(log.interfaces) +
        (none ? " — a trace of another robot, or name the trace interface of "
                "each configured bus (TraceOptions::bus_interfaces, --bus "
                "vcan0,vcan1,...)"
              : ""));
  }
  TraceReport& r = d.s.report;
  r.buses.resize(d.nb);
  for (std::size_t b = 0; b < d.nb; ++b) {
    r.buses[b].name = cfg.buses[b].name;
    r.buses[b].interface = d.names[b];
  }
}

//! The devices (report rows, their buses) and the frame directory of their nodes.
drivers::FrameDirectory classify_devices(Decode& d) {
  const auto& cfg = d.cfg;
  TraceReport& r = d.s.report;
  d.dev_bus.assign(kDevices, d.nb);
  for (int k = 0; k < kJ; ++k) {
    const auto& jc = cfg.joints[static_cast<std::size_t>(k)];
    DeviceCounts& dc = r.devices[static_cast<std::size_t>(k)];
    dc.name = jc.name;
    dc.node = jc.node;
    dc.bus = jc.bus;
    d.dev_bus[static_cast<std::size_t>(k)] = cfg.bus_index(jc.bus);
  }
  r.devices[kImuRow].name = "IMU";
  if (cfg.imu) {
    r.devices[kImuRow].node = cfg.imu->node;
    r.devices[kImuRow].bus = cfg.imu->bus;
    d.dev_bus[kImuRow] = cfg.bus_index(cfg.imu->bus);
  }
  std::vector<drivers::DeviceNode> nodes;
  for (int k = 0; k < kDevices; ++k) {
    if (!d.configured(k)) continue;
    const std::size_t b = d.dev_bus[static_cast<std::size_t>(k)];
    if (b >= d.nb)
      throw std::invalid_argument("decode_trace: " + device_text(r, k) +
                                  ": bus not in configuration " + cfg.source);
    const auto n = static_cast<std::uint8_t>(r.devices[static_cast<std::size_t>(k)].node & 0x7F);
    // Node 0 has no COB-IDs: such a device is never heard, which the feedback check names.
    if (n != 0)
      nodes.push_back({b, n, k == kImuRow ? drivers::kImuDevice : static_cast<std::uint8_t>(k)});
  }
  return drivers::FrameDirectory(d.nb, nodes, static_cast<std::uint8_t>(cfg.master.node & 0x7F));
}

//! Report row of a directory device.
int row_of(std::uint8_t device) { return device == drivers::kImuDevice ? kImuRow : device; }

[[noreturn]] void unknown_node_error(const Decode& d, std::size_t e, std::size_t b,
                                     const drivers::FrameKey& k) {
  const auto& cfg = d.cfg;
  const TraceReport& r = d.s.report;
  const drivers::CanFrame& f = d.entries[e].frame;
  const unsigned n = f.id & 0x7FU;
  std::vector<std::string> here;
  for (int k2 = 0; k2 < kDevices; ++k2)
    if (d.dev_bus[static_cast<std::size_t>(k2)] == b && d.configured(k2))
      here.push_back(std::to_string(r.devices[static_cast<std::size_t>(k2)].node));
  std::string what = d.at(e) + ": frame " + hex_id(f.id) + " on " + cfg.buses[b].name + " ('" +
                     d.names[b] + "') is from node " + std::to_string(n) + ", which ";
  if (k.device != drivers::kNoDevice) {
    const int row = row_of(k.device);
    what += "configuration " + cfg.source + " puts on bus " +
            r.devices[static_cast<std::size_t>(row)].bus + " (" + device_text(r, row) + ")";
  } else {
    what += "configuration " + cfg.source + " does not have";
  }
  what += "; nodes on " + cfg.buses[b].name + ": " + join(here) +
          " (wrong node id or a trace of another robot; TraceOptions::allow_unknown_nodes "
          "counts such frames instead)";
  throw TraceError("trace: " + what);
}

// --- place on the SYNC grid -----------------------------------------------------------------

//! The SYNCs of every bus; the clock bus's make the samples; the others' join the nearest.
SyncGrid sync_grid(Decode& d) {
  TraceSamples& s = d.s;
  TraceReport& r = s.report;
  const std::size_t nb = d.nb;
  SyncGrid g;
  g.syncs.resize(nb);
  for (std::size_t e = 0; e < d.entries.size(); ++e) {
    const drivers::LogEntry& le = d.entries[e];
    if (le.kind == drivers::LogEntry::Kind::kDropCount) {
      ++r.dropcount_lines;
      r.dropped_frames += le.dropped;
      continue;
    }
    const std::size_t b = le.iface < d.bus_of_iface.size() ? d.bus_of_iface[le.iface] : nb;
    if (b >= nb) continue;
    const drivers::CanFrame& f = le.frame;
    if (f.id == co::kSyncId && !f.extended() && !f.error() && !f.remote())
      g.syncs[b].push_back(static_cast<std::uint32_t>(e));
  }
  d.clock = d.cfg.bus_index(d.cfg.joints[0].bus);
  if (d.clock >= nb) d.clock = 0;
  const std::size_t clock = d.clock;
  if (g.syncs[clock].empty())
    throw TraceError("trace: no SYNC (" + hex_id(co::kSyncId) + ") on " +
                     d.cfg.buses[clock].name + " ('" + d.names[clock] + "'), the cycle clock, in " +
                     std::to_string(d.entries.size()) +
                     " entries — not a capture of the cyclic exchange");
  const std::size_t m = g.syncs[clock].size();
  s.t_ns.resize(m);
  s.sync_line.resize(m);
  for (std::size_t j = 0; j < m; ++j) {
    s.t_ns[j] = d.entries[g.syncs[clock][j]].t_ns();
    s.sync_line[j] = d.line_of(g.syncs[clock][j]);
  }
  s.defects.setZero(kDefectRows, static_cast<Eigen::Index>(m));

  // bus SYNC k → sample (or -1), nearest clock SYNC within half a period
  g.sample_of_sync.resize(nb);
  g.hit.resize(nb);
  for (std::size_t b = 0; b < nb; ++b) {
    auto& map = g.sample_of_sync[b];
    map.assign(g.syncs[b].size(), -1);
    r.buses[b].syncs = g.syncs[b].size();
    if (b == clock) {
      for (std::size_t k = 0; k < m; ++k) map[k] = static_cast<std::int64_t>(k);
      continue;
    }
    std::vector<bool> hit(m, false);
    std::size_t j = 0;
    for (std::size_t k = 0; k < g.syncs[b].size(); ++k) {
      const std::int64_t t = d.entries[g.syncs[b][k]].t_ns();
      while (j + 1 < m && std::llabs(s.t_ns[j + 1] - t) <= std::llabs(s.t_ns[j] - t)) ++j;
      const std::int64_t skew = std::llabs(s.t_ns[j] - t);
      // skew ≤ period/2, written without 2·skew: the stamps may be near the end of int64 ns
      // (a SYNC stamped 9223372037 s or later saturates), where 2·skew overflowed.
      const bool near = skew <= d.period_ns / 2;
      if (near && !hit[j]) {
        map[k] = static_cast<std::int64_t>(j);
        hit[j] = true;
        r.buses[b].max_sync_skew_ns = std::max(r.buses[b].max_sync_skew_ns, skew);
      } else {
        // A second SYNC for one sample keeps its frames in that sample (flagged); a SYNC far
        // from every clock SYNC has no sample.
        if (near) map[k] = static_cast<std::int64_t>(j);
        ++r.buses[b].stray_syncs;
        d.flag(j, kClockRow, kStraySync);
        d.push_issue(j, kClockRow, kStraySync, g.syncs[b][k]);
      }
    }
    g.hit[b] = std::move(hit);
  }
  return g;
}

//! Every PDO into its sample: feedback into the sample of the last SYNC of its bus before it,
//! a command into the sample of the first SYNC after it; duplicates and malformed PDOs flagged.
Placed place_frames(Decode& d, const drivers::FrameDirectory& dir, const SyncGrid& g) {
  using drivers::FrameRole;
  TraceSamples& s = d.s;
  TraceReport& r = s.report;
  const auto& cfg = d.cfg;
  const std::size_t nb = d.nb;
  const std::size_t m = s.samples();
  const auto mi = static_cast<Eigen::Index>(m);
  s.q_m.setConstant(kJ, mi, kNaN);
  s.qd_m.setConstant(kJ, mi, kNaN);
  s.tau_cmd.setConstant(kJ, mi, kNaN);
  s.tau_act.setConstant(kJ, mi, kNaN);
  s.statusword.setZero(kJ, mi);
  s.controlword.setZero(kJ, mi);
  s.f_S.setConstant(3, mi, kNaN);
  s.w_S.setConstant(3, mi, kNaN);
  s.imu_counter.assign(m, 0);
  Placed p;
  p.gyro_counter.assign(m, 0);
  p.pos.resize(kJ, mi);
  p.vel.resize(kJ, mi);
  p.have = Eigen::Matrix<std::uint8_t, kDevices, Eigen::Dynamic>::Zero(kDevices, mi);
  std::array<double, kJ> torque_scale{};  // [Nm per 0.1 %]
  for (int k = 0; k < kJ; ++k)
    torque_scale[static_cast<std::size_t>(k)] =
        1e-3 * cfg.joints[static_cast<std::size_t>(k)].rated_torque_Nm;
  const double a_lsb = cfg.imu ? cfg.imu->accel_lsb_mps2 : 0.0;
  const double g_lsb = cfg.imu ? cfg.imu->gyro_lsb_rad_s : 0.0;

  std::vector<std::size_t> seen(nb, 0);  // SYNCs of each bus so far
  for (std::size_t e = 0; e < d.entries.size(); ++e) {
    const drivers::LogEntry& le = d.entries[e];
    if (le.kind != drivers::LogEntry::Kind::kFrame) continue;
    const std::size_t b = le.iface < d.bus_of_iface.size() ? d.bus_of_iface[le.iface] : nb;
    if (b >= nb) {
      ++r.foreign_frames;
      continue;
    }
    BusCounts& bc = r.buses[b];
    ++bc.frames;
    const drivers::CanFrame& f = le.frame;
    if (f.error()) {
      ++bc.error_frames;
      continue;
    }
    if (f.extended() || f.remote() || f.id > 0x7FF) {
      ++r.other_frames;
      continue;
    }
    const drivers::FrameKey key = dir.lookup(b, f.id, false);
    switch (key.role) {
      case FrameRole::kSync:
        ++seen[b];
        continue;
      case FrameRole::kForeignNode:
        if (!d.opts.allow_unknown_nodes) unknown_node_error(d, e, b, key);
        ++r.unknown_frames;
        continue;
      case FrameRole::kDriveRpdo1:
      case FrameRole::kDriveTpdo1:
      case FrameRole::kDriveTpdo2:
      case FrameRole::kImuAccel:
      case FrameRole::kImuGyro:
        break;
      default:  // NMT, EMCY, heartbeats, SDO, other COB-IDs of a device: not sampled
        ++r.other_frames;
        continue;
    }
    // Feedback: the sample of the last SYNC before it; command: of the first SYNC after it.
    const bool command = key.role == FrameRole::kDriveRpdo1;
    std::int64_t js = -1;
    if (command) {
      if (seen[b] < g.sample_of_sync[b].size()) js = g.sample_of_sync[b][seen[b]];
    } else if (seen[b] > 0) {
      js = g.sample_of_sync[b][seen[b] - 1];
    }
    if (js < 0) {
      ++r.unplaced_frames;
      continue;
    }
    const auto j = static_cast<std::size_t>(js);
    const auto ji = static_cast<Eigen::Index>(j);
    const int dv = row_of(key.device);
    DeviceCounts& dc = r.devices[static_cast<std::size_t>(dv)];
    std::uint8_t& h = p.have(dv, ji);
    const bool second = key.role == FrameRole::kDriveTpdo2 || key.role == FrameRole::kImuGyro;
    const std::uint8_t bit = command ? kHaveRpdo1 : second ? kHaveTpdo2 : kHaveTpdo1;
    auto malformed = [&] {
      ++dc.malformed;
      d.flag(j, dv, kMalformed);
      d.push_issue(j, dv, kMalformed, e, f.len);
    };
    if ((h & bit) != 0) {
      ++dc.duplicated;
      d.flag(j, dv, kDuplicate);
      d.push_issue(j, dv, kDuplicate, e);
      if (!command) continue;  // feedback: the first is kept; command: the drive takes the last
    }
    switch (key.role) {
      case FrameRole::kDriveRpdo1: {
        co::DriveRpdo1 v;
        if (co::decode_drive_rpdo1(f, v) != co::PdoStatus::kOk) {
          malformed();
          continue;
        }
        s.controlword(dv, ji) = v.controlword;
        s.tau_cmd(dv, ji) = v.target_torque * torque_scale[static_cast<std::size_t>(dv)];
        if ((h & bit) == 0) ++dc.command_frames;
        break;
      }
      case FrameRole::kDriveTpdo1: {
        co::DriveTpdo1 v;
        if (co::decode_drive_tpdo1(f, v) != co::PdoStatus::kOk) {
          malformed();
          continue;
        }
        s.statusword(dv, ji) = v.statusword;
        p.pos(dv, ji) = v.position;
        s.tau_act(dv, ji) = v.torque * torque_scale[static_cast<std::size_t>(dv)];
        ++dc.feedback_frames;
        break;
      }
      case FrameRole::kDriveTpdo2: {
        co::DriveTpdo2 v;
        if (co::decode_drive_tpdo2(f, v) != co::PdoStatus::kOk) {
          malformed();
          continue;
        }
        p.vel(dv, ji) = v.velocity;
        ++dc.velocity_frames;
        break;
      }
      default: {  // the IMU's TPDO1 (accelerometer) or TPDO2 (gyroscope)
        co::ImuTpdo v;
        if (co::decode_imu_tpdo(f, v) != co::PdoStatus::kOk) {
          malformed();
          continue;
        }
        const bool acc = key.role == FrameRole::kImuAccel;
        model::PointSeries& out = acc ? s.f_S : s.w_S;
        const double lsb = acc ? a_lsb : g_lsb;
        for (Eigen::Index i = 0; i < 3; ++i) out(i, ji) = v.xyz[static_cast<std::size_t>(i)] * lsb;
        (acc ? s.imu_counter : p.gyro_counter)[j] = v.counter;
        ++(acc ? dc.feedback_frames : dc.velocity_frames);
        break;
      }
    }
    h |= bit;
  }
  return p;
}

// --- defects --------------------------------------------------------------------------------

//! Every configured device sent its feedback at least once (else: not this robot's trace).
void require_feedback(Decode& d) {
  TraceReport& r = d.s.report;
  std::vector<std::string> silent;
  for (int k = 0; k < kDevices; ++k) {
    if (!d.configured(k)) continue;
    const DeviceCounts& dc = r.devices[static_cast<std::size_t>(k)];
    if (dc.feedback_frames == 0)
      silent.push_back(device_text(r, k) + ": no TPDO1 (" + hex_id(co::tpdo_id(1, dc.node)) + ")");
  }
  if (!silent.empty())
    throw TraceError("trace: configured device(s) never sent their feedback in " +
                     std::to_string(d.s.samples()) + " SYNC cycle(s) of the trace: " +
                     join(silent) +
                     " — wrong node id, missing IMU frames, or a trace of another robot "
                     "configuration than " +
                     d.cfg.source);
  for (auto& dc : r.devices) dc.has_velocity_tpdo = dc.velocity_frames > 0;
}

//! A trace that ends mid-cycle: its last cycle lacks feedback the cycle before had; dropped
//! (or refused, TraceOptions::drop_partial_last_cycle).
void drop_partial_last_cycle(Decode& d, const Placed& p, const SyncGrid& g) {
  TraceSamples& s = d.s;
  TraceReport& r = s.report;
  std::size_t m = s.samples();
  const auto last = static_cast<Eigen::Index>(m - 1);
  constexpr std::uint8_t kFeedback = kHaveTpdo1 | kHaveTpdo2;
  bool partial = false;
  std::string lacking;
  for (int k = 0; k < kDevices; ++k) {
    if (!d.configured(k)) continue;
    // Expected: what the cycle before had (a device silent then is not expected now).
    const std::uint8_t expect =
        m >= 2 ? static_cast<std::uint8_t>(p.have(k, last - 1) & kFeedback)
               : static_cast<std::uint8_t>(
                     kHaveTpdo1 |
                     (r.devices[static_cast<std::size_t>(k)].velocity_frames > 0 ? kHaveTpdo2 : 0));
    if ((p.have(k, last) & expect) != expect) {
      partial = true;
      lacking += (lacking.empty() ? "" : ", ") + device_text(r, k);
    }
  }
  if (!partial) return;
  if (!d.opts.drop_partial_last_cycle)
    throw TraceError("trace ends mid-cycle: sample " + std::to_string(m - 1) +
                     " (t = " + time_text(s.t_ns[m - 1]) + " s, " +
                     where_text(s.sync_line[m - 1], g.syncs[d.clock][m - 1]) +
                     ", the last SYNC) has no feedback from " + lacking +
                     " before the trace ends at " + d.at(d.entries.size() - 1) +
                     " — a truncated capture");
  r.dropped_partial_last_cycle = true;
  --m;
  s.t_ns.resize(m);
  s.sync_line.resize(m);
  s.imu_counter.resize(m);
  const auto nm = static_cast<Eigen::Index>(m);
  s.q_m.conservativeResize(Eigen::NoChange, nm);
  s.qd_m.conservativeResize(Eigen::NoChange, nm);
  s.tau_cmd.conservativeResize(Eigen::NoChange, nm);
  s.tau_act.conservativeResize(Eigen::NoChange, nm);
  s.statusword.conservativeResize(Eigen::NoChange, nm);
  s.controlword.conservativeResize(Eigen::NoChange, nm);
  s.f_S.conservativeResize(Eigen::NoChange, nm);
  s.w_S.conservativeResize(Eigen::NoChange, nm);
  s.defects.conservativeResize(Eigen::NoChange, nm);
  // Issues already raised for that cycle (stray / missing SYNCs) go with it.
  std::erase_if(r.issues, [&](const TraceIssue& i) { return i.sample >= m; });
  if (m == 0) throw TraceError("trace: no complete SYNC cycle (the only one ends mid-cycle)");
}

//! Samples without a SYNC on a bus other than the clock.
void flag_missing_syncs(Decode& d, const SyncGrid& g) {
  const std::size_t m = d.s.samples();
  for (std::size_t b = 0; b < d.nb; ++b) {
    if (b == d.clock) continue;
    for (std::size_t j = 0; j < m; ++j)
      if (!g.hit[b][j]) {
        ++d.s.report.buses[b].missing_syncs;
        d.flag(j, kClockRow, kMissingSync);
        d.push_issue(j, kClockRow, kMissingSync, g.syncs[d.clock][j]);
      }
  }
}

//! Samples without a device's TPDO1, TPDO2 (when it sends one) or RPDO1 (drives).
void flag_missing_frames(Decode& d, const Placed& p, const SyncGrid& g) {
  const auto nm = static_cast<Eigen::Index>(d.s.samples());
  for (int k = 0; k < kDevices; ++k) {
    if (!d.configured(k)) continue;
    DeviceCounts& dc = d.s.report.devices[static_cast<std::size_t>(k)];
    for (Eigen::Index j = 0; j < nm; ++j) {
      const std::uint8_t h = p.have(k, j);
      const auto ju = static_cast<std::size_t>(j);
      const bool bad = (d.s.defects(k, j) & kMalformed) != 0;
      const std::size_t sync_e = g.syncs[d.clock][ju];
      if (!(h & kHaveTpdo1) && !bad) {
        ++dc.missing_feedback;
        d.flag(ju, k, kMissingFeedback);
        d.push_issue(ju, k, kMissingFeedback, sync_e);
      }
      if (dc.has_velocity_tpdo && !(h & kHaveTpdo2) && !bad) {
        ++dc.missing_velocity;
        d.flag(ju, k, kMissingVelocity);
        d.push_issue(ju, k, kMissingVelocity, sync_e);
      }
      if (k < kJ && !(h & kHaveRpdo1) && !bad) {
        ++dc.missing_command;
        d.flag(ju, k, kMissingCommand);
        d.push_issue(ju, k, kMissingCommand, sync_e);
      }
    }
  }
}

//! IMU sample counter: +1 per sample present (a gap of k samples must advance it by k), and
//! TPDO1 and TPDO2 of one sample with the same counter.
void check_imu_counter(Decode& d, const Placed& p, const SyncGrid& g) {
  if (!d.cfg.imu) return;
  TraceSamples& s = d.s;
  DeviceCounts& dc = s.report.devices[kImuRow];
  const auto nm = static_cast<Eigen::Index>(s.samples());
  std::int64_t prev = -1;
  for (Eigen::Index j = 0; j < nm; ++j) {
    const auto ju = static_cast<std::size_t>(j);
    const std::uint8_t h = p.have(kImuRow, j);
    if ((h & kHaveTpdo1) && (h & kHaveTpdo2) && s.imu_counter[ju] != p.gyro_counter[ju]) {
      ++dc.counter_jumps;
      d.flag(ju, kImuRow, kCounterJump);
      d.push_issue(ju, kImuRow, kCounterJump, g.syncs[d.clock][ju], 0);
    }
    if (!(h & kHaveTpdo1)) continue;
    if (prev >= 0) {
      const auto dist = static_cast<std::uint16_t>(j - prev);
      const auto step = static_cast<std::uint16_t>(s.imu_counter[ju] -
                                                   s.imu_counter[static_cast<std::size_t>(prev)]);
      if (step != dist) {
        ++dc.counter_jumps;
        const auto skipped = static_cast<std::uint16_t>(step - dist);
        dc.counter_skipped += skipped;
        d.flag(ju, kImuRow, kCounterJump);
        d.push_issue(ju, kImuRow, kCounterJump, g.syncs[d.clock][ju], skipped);
      }
    }
    prev = j;
  }
}

//! SYNC period of the clock bus: min/max, and periods off by more than the tolerance.
void check_period(Decode& d, const SyncGrid& g) {
  TraceSamples& s = d.s;
  TraceReport& r = s.report;
  const auto tol_ns =
      static_cast<std::int64_t>(d.opts.period_tolerance * static_cast<double>(d.period_ns));
  for (std::size_t j = 1; j < s.samples(); ++j) {
    const std::int64_t dt = s.t_ns[j] - s.t_ns[j - 1];
    if (j == 1 || dt < r.period_min_ns) r.period_min_ns = dt;
    if (j == 1 || dt > r.period_max_ns) r.period_max_ns = dt;
    // Slow motion: the wall period is not judged (TraceOptions::time_scale).
    if (d.opts.time_scale == 1 && std::llabs(dt - d.period_ns) > tol_ns) {
      ++r.period_off;
      d.flag(j, kClockRow, kPeriodOff);
      d.push_issue(j, kClockRow, kPeriodOff, g.syncs[d.clock][j], dt);
    }
  }
}

// --- velocities -----------------------------------------------------------------------------

//! Positions: the I32 counter unwrapped (modular differences), counts → rad; velocities from
//! the drive's TPDO2 when it sends one, else the difference of positions.
void positions_and_velocities(Decode& d, const Placed& p) {
  TraceSamples& s = d.s;
  const auto nm = static_cast<Eigen::Index>(s.samples());
  s.qd_from_tpdo.resize(kJ);
  for (int k = 0; k < kJ; ++k) {
    const auto& jc = d.cfg.joints[static_cast<std::size_t>(k)];
    const double rad_per_count = 2.0 * std::numbers::pi / static_cast<double>(jc.encoder_counts);
    bool started = false;
    std::int64_t unwrapped = 0;
    std::int32_t last = 0;
    for (Eigen::Index j = 0; j < nm; ++j) {
      if (!(p.have(k, j) & kHaveTpdo1)) continue;
      const std::int32_t q = p.pos(k, j);
      if (!started) {
        unwrapped = q;
        started = true;
      } else {
        unwrapped += static_cast<std::int32_t>(static_cast<std::uint32_t>(q) -
                                               static_cast<std::uint32_t>(last));
      }
      last = q;
      s.q_m(k, j) = static_cast<double>(unwrapped) * rad_per_count;
    }
    const bool tpdo2 = s.report.devices[static_cast<std::size_t>(k)].has_velocity_tpdo;
    if (tpdo2) {
      for (Eigen::Index j = 0; j < nm; ++j)
        if (p.have(k, j) & kHaveTpdo2) s.qd_m(k, j) = p.vel(k, j) * rad_per_count;
    } else {
      difference_velocity(s.q_m, k, s.period_s, s.qd_m);
    }
    s.qd_from_tpdo[static_cast<std::size_t>(k)] = tpdo2;
  }
}

}  // namespace

TraceSamples decode_trace(const config::RobotConfig& cfg, const drivers::CandumpLog& log,
                          const TraceOptions& opts, std::span<const std::size_t> lines) {
  check_arguments(cfg, log, opts, lines);
  Decode d{.cfg = cfg, .opts = opts, .entries = log.entries, .lines = lines};
  d.nb = cfg.buses.size();
  // The wall-clock SYNC period (slow motion: time_scale control periods); the samples are
  // still one control period T apart.
  d.period_ns = static_cast<std::int64_t>(opts.time_scale) * cfg.control_period_us * 1000;
  d.s.period_s = static_cast<double>(cfg.control_period_us) * 1e-6;
  TraceReport& r = d.s.report;
  r.entries = log.entries.size();
  r.has_imu = cfg.imu.has_value();

  // classify
  map_interfaces(d, log);
  const drivers::FrameDirectory dir = classify_devices(d);
  // place on the SYNC grid
  const SyncGrid grid = sync_grid(d);
  const Placed placed = place_frames(d, dir, grid);
  // defects
  require_feedback(d);
  drop_partial_last_cycle(d, placed, grid);
  r.samples = d.s.samples();
  flag_missing_syncs(d, grid);
  flag_missing_frames(d, placed, grid);
  check_imu_counter(d, placed, grid);
  check_period(d, grid);
  for (Eigen::Index j = 0; j < static_cast<Eigen::Index>(r.samples); ++j)
    if (defective_col(d.s.defects, j)) ++r.defective_samples;
  // Issues were raised in several passes: order them by sample.
  std::stable_sort(r.issues.begin(), r.issues.end(),
                   [](const TraceIssue& a, const TraceIssue& b) { return a.sample < b.sample; });
  // velocities
  positions_and_velocities(d, placed);
  return std::move(d.s);
}

TraceSamples read_trace(const config::RobotConfig& cfg, const std::string& path,
                        const TraceOptions& opts) {
  // One read of the whole file (a FIFO or pipe too), so that entries get their line numbers.
  std::FILE* file = std::fopen(path.c_str(), "rb");
  if (file == nullptr)
    throw std::runtime_error(path + ": cannot open the trace for reading: " + std::strerror(errno));
  std::string text;
  std::size_t used = 0;
  struct stat st {};
  // A regular file is read in one go into a buffer of its size (+1 to see the end at once).
  if (fstat(fileno(file), &st) == 0 && S_ISREG(st.st_mode) && st.st_size > 0)
    text.resize(static_cast<std::size_t>(st.st_size) + 1);
  for (;;) {
    if (text.size() - used < (1U << 16))
      text.resize(std::max<std::size_t>(2 * text.size(), 1U << 22));
    const std::size_t n = std::fread(text.data() + used, 1, text.size() - used, file);
    used += n;
    if (n == 0) break;
  }
  const bool failed = std::ferror(file) != 0;
  std::fclose(file);
  if (failed) throw std::runtime_error(path + ": read error in the trace");
  text.resize(used);
  const drivers::CandumpLog log = drivers::parse_candump(text, path);
  const std::vector<std::size_t> lines = entry_lines(text, log.entries.size());
  TraceSamples s = decode_trace(cfg, log, opts, lines);
  s.report.source = path;
  return s;
}

std::size_t first_enabled_sample(const TraceSamples& s) {
  const auto m = static_cast<Eigen::Index>(s.samples());
  for (Eigen::Index j = 0; j < m; ++j) {
    bool all = true;
    for (Eigen::Index d = 0; d < model::kJoints && all; ++d)
      all = operation_enabled(s.statusword(d, j));
    if (all) return static_cast<std::size_t>(j);
  }
  return s.samples();
}

SampleRange enabled_run(const TraceSamples& s) {
  SampleRange r;
  r.first = first_enabled_sample(s);
  std::size_t j = r.first;
  while (j < s.samples()) {
    bool all = true;
    for (Eigen::Index d = 0; d < model::kJoints && all; ++d)
      all = operation_enabled(s.statusword(d, static_cast<Eigen::Index>(j)));
    if (!all) break;
    ++j;
  }
  r.count = j - std::min(r.first, j);
  return r;
}

TraceSamples crop_to_run(const TraceSamples& s, std::size_t first, std::size_t count,
                         const CropOptions& opts) {
  const std::size_t m = s.samples();
  if (first > m || count > m - first) {
    std::string what = "trace: run of " + std::to_string(count) + " sample(s) from sample " +
                       std::to_string(first) + " needs samples up to " +
                       std::to_string(first + count - (count > 0 ? 1 : 0)) + ", the trace has " +
                       std::to_string(m);
    if (m > 0)
      what += " (its last sample " + std::to_string(m - 1) + " at t = " + time_text(s.t_ns[m - 1]) +
              " s" + (s.sync_line[m - 1] ? ", line " + std::to_string(s.sync_line[m - 1]) : "") +
              ")";
    what += s.report.dropped_partial_last_cycle
                ? " — the capture was cut mid-cycle (truncated trace)"
                : " — the trace ends before the run does (truncated trace?)";
    throw TraceError(what);
  }
  const auto f = static_cast<Eigen::Index>(first);
  const auto n = static_cast<Eigen::Index>(count);
  TraceSamples c;
  c.period_s = s.period_s;
  c.first_sample = s.first_sample + first;
  c.t_ns.assign(s.t_ns.begin() + f, s.t_ns.begin() + f + n);
  c.sync_line.assign(s.sync_line.begin() + f, s.sync_line.begin() + f + n);
  c.q_m = s.q_m.middleCols(f, n);
  c.qd_m = s.qd_m.middleCols(f, n);
  c.tau_cmd = s.tau_cmd.middleCols(f, n);
  c.tau_act = s.tau_act.middleCols(f, n);
  c.statusword = s.statusword.middleCols(f, n);
  c.controlword = s.controlword.middleCols(f, n);
  c.f_S = s.f_S.middleCols(f, n);
  c.w_S = s.w_S.middleCols(f, n);
  c.imu_counter.assign(s.imu_counter.begin() + f, s.imu_counter.begin() + f + n);
  c.defects = s.defects.middleCols(f, n);
  c.qd_from_tpdo = s.qd_from_tpdo;
  c.report = s.report;
  TraceReport& r = c.report;

  if (opts.interpolate_isolated) {
    constexpr std::uint16_t kRepairable =
        kMissingFeedback | kMissingVelocity | kMissingCommand | kMalformed;
    const auto full_m = static_cast<Eigen::Index>(m);
    for (int d = 0; d < kDevices; ++d) {
      if (d == kImuRow && !r.has_imu) continue;
      for (Eigen::Index k = 0; k < n; ++k) {
        const Eigen::Index j = f + k;  // index in s
        const std::uint16_t def = s.defects(d, j);
        if (def == 0 || (def & ~kRepairable) != 0 || j == 0 || j + 1 >= full_m) continue;
        if (s.defects(d, j - 1) != 0 || s.defects(d, j + 1) != 0) continue;
        if (d == kImuRow) {
          c.f_S.col(k) = 0.5 * (s.f_S.col(j - 1) + s.f_S.col(j + 1));
          c.w_S.col(k) = 0.5 * (s.w_S.col(j - 1) + s.w_S.col(j + 1));
          c.imu_counter[static_cast<std::size_t>(k)] =
              static_cast<std::uint16_t>(s.imu_counter[static_cast<std::size_t>(j - 1)] + 1U);
        } else {
          if (def & (kMissingFeedback | kMalformed)) {
            c.q_m(d, k) = 0.5 * (s.q_m(d, j - 1) + s.q_m(d, j + 1));
            c.tau_act(d, k) = 0.5 * (s.tau_act(d, j - 1) + s.tau_act(d, j + 1));
            c.statusword(d, k) = s.statusword(d, j - 1);
          }
          if (s.qd_from_tpdo[static_cast<std::size_t>(d)]) {
            if (def & (kMissingVelocity | kMalformed))
              c.qd_m(d, k) = 0.5 * (s.qd_m(d, j - 1) + s.qd_m(d, j + 1));
          } else {
            c.qd_m(d, k) = (c.q_m(d, k) - s.q_m(d, j - 1)) / s.period_s;
          }
          if (def & (kMissingCommand | kMalformed)) {
            c.tau_cmd(d, k) = s.tau_cmd(d, j - 1);
            c.controlword(d, k) = s.controlword(d, j - 1);
          }
        }
        c.defects(d, k) = kInterpolated;
        ++r.interpolated;
      }
    }
  }

  std::size_t defective = 0;
  Eigen::Index first_bad = -1;
  for (Eigen::Index k = 0; k < n; ++k)
    if (defective_col(c.defects, k)) {
      if (first_bad < 0) first_bad = k;
      ++defective;
    }
  r.defective_samples = defective;
  if (defective > opts.max_defective_samples) {
    const std::size_t j = first + static_cast<std::size_t>(first_bad);
    std::string what = "trace: run [" + std::to_string(first) + ", " +
                       std::to_string(first + count) + ") has " + std::to_string(defective) +
                       " defective sample(s), at most " +
                       std::to_string(opts.max_defective_samples) + " allowed; first: ";
    // The listed issue of that sample when there is one (it has the frame's line), else the
    // defect bits with the sample's SYNC.
    const auto it = std::find_if(r.issues.begin(), r.issues.end(), [&](const TraceIssue& i) {
      return i.sample == j && (c.defects(i.row, first_bad) & i.defect) != 0;
    });
    if (it != r.issues.end()) {
      what += issue_text(r, *it);
    } else {
      for (int d = 0; d < kDefectRows; ++d) {
        const std::uint16_t def = c.defects(d, first_bad) & kDefectMask;
        if (def == 0) continue;
        what += "sample " + std::to_string(j) + " (t = " + time_text(s.t_ns[j]) + " s" +
                (s.sync_line[j] ? ", line " + std::to_string(s.sync_line[j]) : "") +
                "): " + device_text(r, d) + ": " + describe_defects(def, d == kImuRow);
        break;
      }
    }
    throw TraceError(what);
  }
  std::erase_if(r.issues,
                [&](const TraceIssue& i) { return i.sample < first || i.sample >= first + count; });
  return c;
}

std::string summarize(const TraceReport& r) {
  std::string s = (r.source.empty() ? std::string("trace") : r.source) + ": " +
                  std::to_string(r.samples) + " sample(s) from " + std::to_string(r.entries) +
                  " entries";
  if (r.samples >= 2)
    s += ", SYNC period " + std::to_string(static_cast<double>(r.period_min_ns) * 1e-6) + " .. " +
         std::to_string(static_cast<double>(r.period_max_ns) * 1e-6) + " ms (" +
         std::to_string(r.period_off) + " off)";
  s += ", " + std::to_string(r.defective_samples) + " defective sample(s)\n";
  for (int d = 0; d < kDevices; ++d) {
    if (d == kImuRow && !r.has_imu) continue;
    const DeviceCounts& c = r.devices[static_cast<std::size_t>(d)];
    s += "  " + device_text(r, d) + ": " + std::to_string(c.feedback_frames) + " TPDO1, " +
         std::to_string(c.velocity_frames) + " TPDO2";
    if (d != kImuRow) s += ", " + std::to_string(c.command_frames) + " RPDO1";
    s += "; missing " + std::to_string(c.missing_feedback) + " TPDO1";
    if (c.has_velocity_tpdo) s += ", " + std::to_string(c.missing_velocity) + " TPDO2";
    if (d != kImuRow) s += ", " + std::to_string(c.missing_command) + " RPDO1";
    s += "; " + std::to_string(c.duplicated) + " duplicated, " + std::to_string(c.malformed) +
         " malformed";
    if (d == kImuRow)
      s += ", " + std::to_string(c.counter_jumps) + " counter jump(s) (" +
           std::to_string(c.counter_skipped) + " skipped)";
    s += "\n";
  }
  for (const BusCounts& b : r.buses)
    s += "  bus " + b.name + " ('" + b.interface + "'): " + std::to_string(b.frames) + " frames, " +
         std::to_string(b.syncs) + " SYNC, " + std::to_string(b.missing_syncs) + " missing, " +
         std::to_string(b.stray_syncs) + " stray, max skew " +
         std::to_string(static_cast<double>(b.max_sync_skew_ns) * 1e-3) + " us, " +
         std::to_string(b.error_frames) + " error frame(s)\n";
  s += "  capture: " + std::to_string(r.dropped_frames) + " frame(s) dropped (" +
       std::to_string(r.dropcount_lines) + " DROPCOUNT line(s)); " +
       std::to_string(r.unknown_frames) + " of unknown nodes, " + std::to_string(r.foreign_frames) +
       " on other interfaces, " + std::to_string(r.other_frames) + " other, " +
       std::to_string(r.unplaced_frames) + " outside the SYNC cycles" +
       (r.dropped_partial_last_cycle ? "; last cycle cut mid-cycle (dropped)" : "") +
       (r.interpolated ? "; " + std::to_string(r.interpolated) + " value(s) interpolated" : "") +
       "\n";
  const std::size_t shown = std::min<std::size_t>(r.issues.size(), 10);
  for (std::size_t i = 0; i < shown; ++i) s += "  " + issue_text(r, r.issues[i]) + "\n";
  if (r.issues_total > shown)
    s += "  ... " + std::to_string(r.issues_total - shown) + " more issue(s)\n";
  return s;
}

}  // namespace ilcan::estimation
