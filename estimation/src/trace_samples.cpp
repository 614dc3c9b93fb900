// Trace → samples (see trace_samples.hpp for the frame → sample rule). Two passes over the
// entries: the first collects the SYNCs of every bus and matches them to the clock bus's, the
// second places every PDO in its sample through a per-bus table of the 2048 11-bit ids.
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
#include "ilcan/drivers/pdo.hpp"

namespace ilcan::estimation {

namespace co = drivers::canopen;

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr int kDevices = model::kJoints + 1;  // joints, then the IMU

//! What an 11-bit id means on one bus.
enum class Role : std::uint8_t {
  kOther,        //!< NMT, EMCY, heartbeat, SDO, other PDOs of configured nodes: not sampled
  kSync,         //!< 0x080
  kRpdo1,        //!< drive RPDO1 (controller → drive)
  kTpdo1,        //!< drive TPDO1
  kTpdo2,        //!< drive TPDO2
  kImu1,         //!< IMU TPDO1 (accelerometer)
  kImu2,         //!< IMU TPDO2 (gyroscope)
  kUnknownNode,  //!< a CANopen node id the configuration does not have
  kWrongBus,     //!< a configured node on a bus it is not configured on
};

struct Slot {
  Role role = Role::kOther;
  std::uint8_t dev = 0;  //!< joint index, or kImuRow
};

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

TraceSamples decode_trace(const config::RobotConfig& cfg, const drivers::CandumpLog& log,
                          const TraceOptions& opts, std::span<const std::size_t> lines) {
  constexpr int kJ = model::kJoints;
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
  const std::span<const drivers::LogEntry> entries(log.entries);
  if (!lines.empty() && lines.size() != entries.size())
    throw std::invalid_argument("decode_trace: " + std::to_string(lines.size()) +
                                " line numbers for " + std::to_string(entries.size()) + " entries");
  auto line_of = [&](std::size_t e) -> std::size_t { return lines.empty() ? 0 : lines[e]; };
  auto at = [&](std::size_t e) {
    return where_text(line_of(e), e) + " (t = " + time_text(entries[e].t_ns()) + " s)";
  };
  const std::size_t nb = cfg.buses.size();
  if (opts.time_scale < 1)
    throw std::invalid_argument("decode_trace: time scale " + std::to_string(opts.time_scale) +
                                ", expected >= 1");
  // The wall-clock SYNC period (slow motion: time_scale control periods); the samples are
  // still one control period T apart.
  const std::int64_t period_ns =
      static_cast<std::int64_t>(opts.time_scale) * cfg.control_period_us * 1000;
  const double T = static_cast<double>(cfg.control_period_us) * 1e-6;

  TraceSamples s;
  s.period_s = T;
  TraceReport& r = s.report;
  r.entries = entries.size();
  r.has_imu = cfg.imu.has_value();

  // --- interfaces → configured buses -------------------------------------------------------
  std::vector<std::string> names;
  for (std::size_t b = 0; b < nb; ++b)
    names.push_back(opts.bus_interfaces.empty() ? cfg.buses[b].interface : opts.bus_interfaces[b]);
  std::vector<std::size_t> bus_of_iface(log.interfaces.size(), nb);
  std::vector<bool> bus_found(nb, false);
  for (std::size_t i = 0; i < log.interfaces.size(); ++i)
    for (std::size_t b = 0; b < nb; ++b)
      if (log.interfaces[i] == names[b]) {
        bus_of_iface[i] = b;
        bus_found[b] = true;
      }
  {
    std::vector<std::string> missing;
    for (std::size_t b = 0; b < nb; ++b)
      if (!bus_found[b]) missing.push_back("'" + names[b] + "' (bus " + cfg.buses[b].name + ")");
    if (!missing.empty()) {
      const bool none = missing.size() == nb;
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
  }
  r.buses.resize(nb);
  for (std::size_t b = 0; b < nb; ++b) {
    r.buses[b].name = cfg.buses[b].name;
    r.buses[b].interface = names[b];
  }

  // --- devices and the id tables --------------------------------------------------------------
  std::vector<std::size_t> dev_bus(kDevices, nb);
  for (int d = 0; d < kJ; ++d) {
    const auto& jc = cfg.joints[static_cast<std::size_t>(d)];
    DeviceCounts& dc = r.devices[static_cast<std::size_t>(d)];
    dc.name = jc.name;
    dc.node = jc.node;
    dc.bus = jc.bus;
    dev_bus[static_cast<std::size_t>(d)] = cfg.bus_index(jc.bus);
  }
  r.devices[kImuRow].name = "IMU";
  if (cfg.imu) {
    r.devices[kImuRow].node = cfg.imu->node;
    r.devices[kImuRow].bus = cfg.imu->bus;
    dev_bus[kImuRow] = cfg.bus_index(cfg.imu->bus);
  }
  for (std::size_t d = 0; d < dev_bus.size(); ++d)
    if ((d < static_cast<std::size_t>(kJ) || cfg.imu) && dev_bus[d] >= nb)
      throw std::invalid_argument("decode_trace: " + device_text(r, static_cast<int>(d)) +
                                  ": bus not in configuration " + cfg.source);
  // node → device on each bus, and anywhere
  std::vector<std::array<int, 128>> dev_of_node(nb);
  for (auto& a : dev_of_node) a.fill(-1);
  std::array<int, 128> any_dev{};
  any_dev.fill(-1);
  for (int d = 0; d < kDevices; ++d) {
    if (d == kImuRow && !cfg.imu) continue;
    const std::uint8_t n = r.devices[static_cast<std::size_t>(d)].node;
    dev_of_node[dev_bus[static_cast<std::size_t>(d)]][n & 0x7F] = d;
    any_dev[n & 0x7F] = d;
  }
  std::vector<std::array<Slot, 2048>> table(nb);
  for (std::size_t b = 0; b < nb; ++b) {
    auto& t = table[b];
    t[co::kSyncId] = {Role::kSync, 0};
    for (std::uint32_t id = 0x081; id < 0x780; ++id) {
      const std::uint32_t fn = id & 0x780U;
      const std::uint32_t n = id & 0x7FU;
      if (n == 0) continue;
      const bool node_range = fn == 0x080 || (fn >= 0x180 && fn <= 0x680) || fn == 0x700;
      if (!node_range) continue;
      const int d = dev_of_node[b][n];
      if (d < 0) {
        t[id] = {any_dev[n] < 0 ? Role::kUnknownNode : Role::kWrongBus,
                 static_cast<std::uint8_t>(std::max(any_dev[n], 0))};
        continue;
      }
      const auto dev = static_cast<std::uint8_t>(d);
      Role role = Role::kOther;
      if (d == kImuRow) {
        if (id == co::tpdo_id(1, static_cast<std::uint8_t>(n))) role = Role::kImu1;
        if (id == co::tpdo_id(2, static_cast<std::uint8_t>(n))) role = Role::kImu2;
      } else {
        if (id == co::tpdo_id(1, static_cast<std::uint8_t>(n))) role = Role::kTpdo1;
        if (id == co::tpdo_id(2, static_cast<std::uint8_t>(n))) role = Role::kTpdo2;
        if (id == co::rpdo_id(1, static_cast<std::uint8_t>(n))) role = Role::kRpdo1;
      }
      t[id] = {role, dev};
    }
    // The master's own heartbeat (ilcan-rt sends it from its loop; the drives consume it).
    t[0x700U + (cfg.master.node & 0x7FU)] = {Role::kOther, 0};
  }
  auto unknown_error = [&](std::size_t e, std::size_t b, const Slot& sl) {
    const drivers::CanFrame& f = entries[e].frame;
    const unsigned n = f.id & 0x7FU;
    std::vector<std::string> here;
    for (int d = 0; d < kDevices; ++d)
      if (dev_bus[static_cast<std::size_t>(d)] == b && (d < kJ || cfg.imu))
        here.push_back(std::to_string(r.devices[static_cast<std::size_t>(d)].node));
    std::string what = at(e) + ": frame " + hex_id(f.id) + " on " + cfg.buses[b].name + " ('" +
                       names[b] + "') is from node " + std::to_string(n) + ", which ";
    if (sl.role == Role::kWrongBus)
      what += "configuration " + cfg.source + " puts on bus " + r.devices[sl.dev].bus + " (" +
              device_text(r, sl.dev) + ")";
    else
      what += "configuration " + cfg.source + " does not have";
    what += "; nodes on " + cfg.buses[b].name + ": " + join(here) +
            " (wrong node id or a trace of another robot; TraceOptions::allow_unknown_nodes "
            "counts such frames instead)";
    throw TraceError("trace: " + what);
  };

  // --- pass 1: SYNCs per bus ------------------------------------------------------------------
  std::vector<std::vector<std::uint32_t>> syncs(nb);  // entry indices
  for (std::size_t e = 0; e < entries.size(); ++e) {
    const drivers::LogEntry& le = entries[e];
    if (le.kind == drivers::LogEntry::Kind::kDropCount) {
      ++r.dropcount_lines;
      r.dropped_frames += le.dropped;
      continue;
    }
    const std::size_t b = le.iface < bus_of_iface.size() ? bus_of_iface[le.iface] : nb;
    if (b >= nb) continue;
    const drivers::CanFrame& f = le.frame;
    if (f.id == co::kSyncId && !f.extended() && !f.error() && !f.remote())
      syncs[b].push_back(static_cast<std::uint32_t>(e));
  }
  std::size_t clock = cfg.bus_index(cfg.joints[0].bus);
  if (clock >= nb) clock = 0;
  if (syncs[clock].empty())
    throw TraceError("trace: no SYNC (" + hex_id(co::kSyncId) + ") on " + cfg.buses[clock].name +
                     " ('" + names[clock] + "'), the cycle clock, in " +
                     std::to_string(entries.size()) +
                     " entries — not a capture of the cyclic exchange");
  std::size_t m = syncs[clock].size();
  s.t_ns.resize(m);
  s.sync_line.resize(m);
  for (std::size_t j = 0; j < m; ++j) {
    s.t_ns[j] = entries[syncs[clock][j]].t_ns();
    s.sync_line[j] = line_of(syncs[clock][j]);
  }
  s.defects.setZero(kDefectRows, static_cast<Eigen::Index>(m));

  auto push_issue = [&](std::size_t j, int row, std::uint16_t defect, std::size_t e,
                        std::int64_t value = 0) {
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
  };
  auto flag = [&](std::size_t j, int row, std::uint16_t defect) {
    s.defects(row, static_cast<Eigen::Index>(j)) |= defect;
  };

  // bus SYNC k → sample (or -1), nearest clock SYNC within half a period
  std::vector<std::vector<std::int64_t>> sample_of_sync(nb);
  std::vector<std::vector<bool>> sync_hit(nb);  // sample has a SYNC of bus b (not the clock)
  for (std::size_t b = 0; b < nb; ++b) {
    auto& map = sample_of_sync[b];
    map.assign(syncs[b].size(), -1);
    r.buses[b].syncs = syncs[b].size();
    if (b == clock) {
      for (std::size_t k = 0; k < m; ++k) map[k] = static_cast<std::int64_t>(k);
      continue;
    }
    std::vector<bool> hit(m, false);
    std::size_t j = 0;
    for (std::size_t k = 0; k < syncs[b].size(); ++k) {
      const std::int64_t t = entries[syncs[b][k]].t_ns();
      while (j + 1 < m && std::llabs(s.t_ns[j + 1] - t) <= std::llabs(s.t_ns[j] - t)) ++j;
      const std::int64_t skew = std::llabs(s.t_ns[j] - t);
      // skew ≤ period/2, written without 2·skew: the stamps may be near the end of int64 ns
      // (a SYNC stamped 9223372037 s or later saturates), where 2·skew overflowed.
      const bool near = skew <= period_ns / 2;
      if (near && !hit[j]) {
        map[k] = static_cast<std::int64_t>(j);
        hit[j] = true;
        r.buses[b].max_sync_skew_ns = std::max(r.buses[b].max_sync_skew_ns, skew);
      } else {
        // A second SYNC for one sample keeps its frames in that sample (flagged); a SYNC far
        // from every clock SYNC has no sample.
        if (near) map[k] = static_cast<std::int64_t>(j);
        ++r.buses[b].stray_syncs;
        flag(j, kClockRow, kStraySync);
        push_issue(j, kClockRow, kStraySync, syncs[b][k]);
      }
    }
    sync_hit[b] = std::move(hit);
  }

  // --- pass 2: place the PDOs -----------------------------------------------------------------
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
  std::vector<std::uint16_t> gyro_counter(m, 0);
  Eigen::Matrix<std::int32_t, kJ, Eigen::Dynamic> pos(kJ, mi);
  Eigen::Matrix<std::int32_t, kJ, Eigen::Dynamic> vel(kJ, mi);
  Eigen::Matrix<std::uint8_t, kDevices, Eigen::Dynamic> have =
      Eigen::Matrix<std::uint8_t, kDevices, Eigen::Dynamic>::Zero(kDevices, mi);
  std::array<double, kJ> torque_scale{};  // [Nm per 0.1 %]
  for (int d = 0; d < kJ; ++d)
    torque_scale[static_cast<std::size_t>(d)] =
        1e-3 * cfg.joints[static_cast<std::size_t>(d)].rated_torque_Nm;
  const double a_lsb = cfg.imu ? cfg.imu->accel_lsb_mps2 : 0.0;
  const double g_lsb = cfg.imu ? cfg.imu->gyro_lsb_rad_s : 0.0;

  std::vector<std::size_t> seen(nb, 0);  // SYNCs of each bus so far
  for (std::size_t e = 0; e < entries.size(); ++e) {
    const drivers::LogEntry& le = entries[e];
    if (le.kind != drivers::LogEntry::Kind::kFrame) continue;
    const std::size_t b = le.iface < bus_of_iface.size() ? bus_of_iface[le.iface] : nb;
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
    const Slot sl = table[b][f.id];
    switch (sl.role) {
      case Role::kSync:
        ++seen[b];
        continue;
      case Role::kOther:
        ++r.other_frames;
        continue;
      case Role::kUnknownNode:
      case Role::kWrongBus:
        if (!opts.allow_unknown_nodes) unknown_error(e, b, sl);
        ++r.unknown_frames;
        continue;
      default:
        break;
    }
    // Feedback: the sample of the last SYNC before it; command: of the first SYNC after it.
    const bool command = sl.role == Role::kRpdo1;
    std::int64_t js = -1;
    if (command) {
      if (seen[b] < sample_of_sync[b].size()) js = sample_of_sync[b][seen[b]];
    } else if (seen[b] > 0) {
      js = sample_of_sync[b][seen[b] - 1];
    }
    if (js < 0) {
      ++r.unplaced_frames;
      continue;
    }
    const auto j = static_cast<std::size_t>(js);
    const auto ji = static_cast<Eigen::Index>(j);
    const int d = sl.dev;
    DeviceCounts& dc = r.devices[static_cast<std::size_t>(d)];
    std::uint8_t& h = have(d, ji);
    const std::uint8_t bit = command                                               ? kHaveRpdo1
                             : (sl.role == Role::kTpdo2 || sl.role == Role::kImu2) ? kHaveTpdo2
                                                                                   : kHaveTpdo1;
    auto malformed = [&] {
      ++dc.malformed;
      flag(j, d, kMalformed);
      push_issue(j, d, kMalformed, e, f.len);
    };
    if ((h & bit) != 0) {
      ++dc.duplicated;
      flag(j, d, kDuplicate);
      push_issue(j, d, kDuplicate, e);
      if (!command) continue;  // feedback: the first is kept; command: the drive takes the last
    }
    switch (sl.role) {
      case Role::kRpdo1: {
        co::DriveRpdo1 p;
        if (co::decode_drive_rpdo1(f, p) != co::PdoStatus::kOk) {
          malformed();
          continue;
        }
        s.controlword(d, ji) = p.controlword;
        s.tau_cmd(d, ji) = p.target_torque * torque_scale[static_cast<std::size_t>(d)];
        if ((h & bit) == 0) ++dc.command_frames;
        break;
      }
      case Role::kTpdo1: {
        co::DriveTpdo1 p;
        if (co::decode_drive_tpdo1(f, p) != co::PdoStatus::kOk) {
          malformed();
          continue;
        }
        s.statusword(d, ji) = p.statusword;
        pos(d, ji) = p.position;
        s.tau_act(d, ji) = p.torque * torque_scale[static_cast<std::size_t>(d)];
        ++dc.feedback_frames;
        break;
      }
      case Role::kTpdo2: {
        co::DriveTpdo2 p;
        if (co::decode_drive_tpdo2(f, p) != co::PdoStatus::kOk) {
          malformed();
          continue;
        }
        vel(d, ji) = p.velocity;
        ++dc.velocity_frames;
        break;
      }
      case Role::kImu1:
      case Role::kImu2: {
        co::ImuTpdo p;
        if (co::decode_imu_tpdo(f, p) != co::PdoStatus::kOk) {
          malformed();
          continue;
        }
        const bool acc = sl.role == Role::kImu1;
        model::PointSeries& out = acc ? s.f_S : s.w_S;
        const double lsb = acc ? a_lsb : g_lsb;
        for (Eigen::Index i = 0; i < 3; ++i) out(i, ji) = p.xyz[static_cast<std::size_t>(i)] * lsb;
        (acc ? s.imu_counter : gyro_counter)[j] = p.counter;
        ++(acc ? dc.feedback_frames : dc.velocity_frames);
        break;
      }
      default:
        break;
    }
    h |= bit;
  }

  // --- structure: every configured device spoke -------------------------------------------
  {
    std::vector<std::string> silent;
    for (int d = 0; d < kDevices; ++d) {
      if (d == kImuRow && !cfg.imu) continue;
      const DeviceCounts& dc = r.devices[static_cast<std::size_t>(d)];
      if (dc.feedback_frames == 0)
        silent.push_back(device_text(r, d) + ": no TPDO1 (" + hex_id(co::tpdo_id(1, dc.node)) +
                         ")");
    }
    if (!silent.empty())
      throw TraceError("trace: configured device(s) never sent their feedback in " +
                       std::to_string(m) + " SYNC cycle(s) of the trace: " + join(silent) +
                       " — wrong node id, missing IMU frames, or a trace of another robot "
                       "configuration than " +
                       cfg.source);
  }
  for (int d = 0; d < kDevices; ++d)
    r.devices[static_cast<std::size_t>(d)].has_velocity_tpdo =
        r.devices[static_cast<std::size_t>(d)].velocity_frames > 0;

  // --- a trace that ends mid-cycle ------------------------------------------------------------
  if (m >= 1) {
    const auto last = static_cast<Eigen::Index>(m - 1);
    constexpr std::uint8_t kFeedback = kHaveTpdo1 | kHaveTpdo2;
    bool partial = false;
    std::string lacking;
    for (int d = 0; d < kDevices; ++d) {
      if (d == kImuRow && !cfg.imu) continue;
      // Expected: what the cycle before had (a device silent then is not expected now).
      const std::uint8_t expect =
          m >= 2
              ? static_cast<std::uint8_t>(have(d, last - 1) & kFeedback)
              : static_cast<std::uint8_t>(
                    kHaveTpdo1 |
                    (r.devices[static_cast<std::size_t>(d)].velocity_frames > 0 ? kHaveTpdo2 : 0));
      if ((have(d, last) & expect) != expect) {
        partial = true;
        lacking += (lacking.empty() ? "" : ", ") + device_text(r, d);
      }
    }
    if (partial) {
      if (!opts.drop_partial_last_cycle)
        throw TraceError("trace ends mid-cycle: sample " + std::to_string(m - 1) +
                         " (t = " + time_text(s.t_ns[m - 1]) + " s, " +
                         where_text(s.sync_line[m - 1], syncs[clock][m - 1]) +
                         ", the last SYNC) has no feedback from " + lacking +
                         " before the trace ends at " + at(entries.size() - 1) +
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
  }
  r.samples = m;
  const auto nm = static_cast<Eigen::Index>(m);
  for (std::size_t b = 0; b < nb; ++b) {
    if (b == clock) continue;
    for (std::size_t j = 0; j < m; ++j)
      if (!sync_hit[b][j]) {
        ++r.buses[b].missing_syncs;
        flag(j, kClockRow, kMissingSync);
        push_issue(j, kClockRow, kMissingSync, syncs[clock][j]);
      }
  }

  // --- missing frames, values, counters -------------------------------------------------------
  for (int d = 0; d < kDevices; ++d) {
    if (d == kImuRow && !cfg.imu) continue;
    DeviceCounts& dc = r.devices[static_cast<std::size_t>(d)];
    for (Eigen::Index j = 0; j < nm; ++j) {
      const std::uint8_t h = have(d, j);
      const auto ju = static_cast<std::size_t>(j);
      const bool bad = (s.defects(d, j) & kMalformed) != 0;
      const std::size_t sync_e = syncs[clock][ju];
      if (!(h & kHaveTpdo1) && !bad) {
        ++dc.missing_feedback;
        flag(ju, d, kMissingFeedback);
        push_issue(ju, d, kMissingFeedback, sync_e);
      }
      if (dc.has_velocity_tpdo && !(h & kHaveTpdo2) && !bad) {
        ++dc.missing_velocity;
        flag(ju, d, kMissingVelocity);
        push_issue(ju, d, kMissingVelocity, sync_e);
      }
      if (d < kJ && !(h & kHaveRpdo1) && !bad) {
        ++dc.missing_command;
        flag(ju, d, kMissingCommand);
        push_issue(ju, d, kMissingCommand, sync_e);
      }
    }
  }
  // Positions: unwrap the I32 counter (modular differences), counts → rad.
  for (int d = 0; d < kJ; ++d) {
    const auto& jc = cfg.joints[static_cast<std::size_t>(d)];
    const double rad_per_count = 2.0 * std::numbers::pi / static_cast<double>(jc.encoder_counts);
    bool started = false;
    std::int64_t unwrapped = 0;
    std::int32_t last = 0;
    for (Eigen::Index j = 0; j < nm; ++j) {
      if (!(have(d, j) & kHaveTpdo1)) continue;
      const std::int32_t p = pos(d, j);
      if (!started) {
        unwrapped = p;
        started = true;
      } else {
        unwrapped += static_cast<std::int32_t>(static_cast<std::uint32_t>(p) -
                                               static_cast<std::uint32_t>(last));
      }
      last = p;
      s.q_m(d, j) = static_cast<double>(unwrapped) * rad_per_count;
    }
    if (r.devices[static_cast<std::size_t>(d)].has_velocity_tpdo) {
      for (Eigen::Index j = 0; j < nm; ++j)
        if (have(d, j) & kHaveTpdo2) s.qd_m(d, j) = vel(d, j) * rad_per_count;
    } else {
      difference_velocity(s.q_m, d, T, s.qd_m);
    }
  }
  s.qd_from_tpdo.resize(kJ);
  for (int d = 0; d < kJ; ++d)
    s.qd_from_tpdo[static_cast<std::size_t>(d)] =
        r.devices[static_cast<std::size_t>(d)].has_velocity_tpdo;
  // IMU sample counter: +1 per sample present (a gap of k samples must advance it by k).
  if (cfg.imu) {
    DeviceCounts& dc = r.devices[kImuRow];
    std::int64_t prev = -1;
    for (Eigen::Index j = 0; j < nm; ++j) {
      const auto ju = static_cast<std::size_t>(j);
      const std::uint8_t h = have(kImuRow, j);
      if ((h & kHaveTpdo1) && (h & kHaveTpdo2) && s.imu_counter[ju] != gyro_counter[ju]) {
        ++dc.counter_jumps;
        flag(ju, kImuRow, kCounterJump);
        push_issue(ju, kImuRow, kCounterJump, syncs[clock][ju], 0);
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
          flag(ju, kImuRow, kCounterJump);
          push_issue(ju, kImuRow, kCounterJump, syncs[clock][ju], skipped);
        }
      }
      prev = j;
    }
  }
  // SYNC period of the clock bus.
  const auto tol_ns =
      static_cast<std::int64_t>(opts.period_tolerance * static_cast<double>(period_ns));
  for (std::size_t j = 1; j < m; ++j) {
    const std::int64_t dt = s.t_ns[j] - s.t_ns[j - 1];
    if (j == 1 || dt < r.period_min_ns) r.period_min_ns = dt;
    if (j == 1 || dt > r.period_max_ns) r.period_max_ns = dt;
    // Slow motion: the wall period is not judged (TraceOptions::time_scale).
    if (opts.time_scale == 1 && std::llabs(dt - period_ns) > tol_ns) {
      ++r.period_off;
      flag(j, kClockRow, kPeriodOff);
      push_issue(j, kClockRow, kPeriodOff, syncs[clock][j], dt);
    }
  }
  for (Eigen::Index j = 0; j < nm; ++j)
    if (defective_col(s.defects, j)) ++r.defective_samples;
  // Issues were raised in several passes: order them by sample.
  std::stable_sort(r.issues.begin(), r.issues.end(),
                   [](const TraceIssue& a, const TraceIssue& b) { return a.sample < b.sample; });
  return s;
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
