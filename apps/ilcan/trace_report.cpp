// ilcan trace report -c CONFIG FILE — what a CAN engineer looks for in a CANopen trace, read
// passively (no device is asked anything): per node the CiA 402 state timeline (statusword from
// TPDO1 and SDO upload replies of 0x6041), every EMCY with its CiA 301/402 text, heartbeat health
// (state changes, gaps against the 0x1017 producer time the master wrote by SDO, else the median
// period); NMT commands and signs of a second master; per bus the SYNC period jitter, SYNC ->
// TPDO1 latency per node (min/p50/p99/max), RPDO coherence (every joint's setpoint of a cycle
// inside one SYNC window; split cycles flagged), bus load per 100 ms and error frames.
#include <algorithm>
#include <limits>
#include <array>
#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "commands.hpp"
#include "trace_buses.hpp"
#include "trace_time_steps.hpp"
#include "ilcan/config/robot_config.hpp"
#include "ilcan/drivers/bus_load.hpp"
#include "ilcan/drivers/canopen.hpp"
#include "ilcan/drivers/emcy.hpp"
#include "ilcan/drivers/error_frame.hpp"
#include "ilcan/drivers/heartbeat.hpp"
#include "ilcan/drivers/load_windows.hpp"
#include "ilcan/drivers/nmt.hpp"
#include "ilcan/drivers/pdo.hpp"
#include "ilcan/drivers/trace_formats.hpp"
#include "ilcan/drivers/trace_stats.hpp"
#include "ilcan/io/atomic_file.hpp"
#include "ilcan/rt/frame_directory.hpp"

namespace ilcan::app {
namespace {

// dt − T for a SYNC interval dt [ns], saturating: after a step back from a stamp past 2262
// (saturated to INT64_MAX) an interval is near INT64_MIN, and dt − T or |dt − T| would overflow.
std::int64_t minus_period(std::int64_t dt, std::int64_t period_ns) {
  constexpr std::int64_t kMin = std::numeric_limits<std::int64_t>::min() + 1;
  return dt < kMin + period_ns ? kMin : dt - period_ns;
}

namespace co = drivers::canopen;

struct ReportOptions {
  std::string config;
  std::string file;
  std::string bus_map;
  bool skip_bad = false;
  std::size_t max_events = 12;
  std::string out;  // --out DIR
};

constexpr std::int64_t kLoadWindowNs = 100'000'000;  // bus load window [ns]

//! A series of integer values [ns]: its exact distribution (drivers::ValueHistogram: memory
//! per distinct value, so a streamed trace of any length fits), and with --out every value in
//! order for the CSV files.
class Series {
 public:
  void add(std::int64_t v) {
    h_.add(v);
    if (keep_) all_.push_back(v);
  }
  void keep_values(bool keep) { keep_ = keep; }
  [[nodiscard]] bool empty() const { return h_.empty(); }
  [[nodiscard]] std::uint64_t size() const { return h_.count(); }
  [[nodiscard]] const std::vector<std::int64_t>& values() const { return all_; }
  //! The distinct values ascending, with their counts.
  [[nodiscard]] std::vector<drivers::ValueHistogram::Bin> bins() const { return h_.sorted(); }

 private:
  drivers::ValueHistogram h_;
  bool keep_ = false;
  std::vector<std::int64_t> all_;
};

//! The p-quantile (0..1) of n values given as ascending bins: the element at round(p (n - 1))
//! of the sorted values; 0 when empty.
double percentile(const std::vector<drivers::ValueHistogram::Bin>& bins, std::uint64_t n,
                  double p) {
  if (n == 0) return 0;
  const auto i = static_cast<std::uint64_t>(std::lround(p * static_cast<double>(n - 1)));
  return static_cast<double>(drivers::nth_value(bins, i));
}

//! A timed text event.
struct Event {
  std::int64_t t_ns;
  std::string text;
};

struct NodeStats {
  std::string name;
  std::size_t bus = 0;
  std::uint8_t node = 0;
  bool drive = true;
  std::vector<Event> states;  // CiA 402 state changes
  int last_state = -1;
  std::uint64_t statuswords = 0;
  std::vector<Event> emcy;
  Series latency_ns;  // SYNC -> TPDO1
  // Heartbeat.
  std::uint64_t beats = 0;
  std::int64_t last_beat = 0;
  Series beat_gaps;
  std::vector<Event> nmt_states;
  co::NmtState nmt = co::NmtState::kUnknown;
  std::uint32_t producer_ms = 0;  // 0x1017 written by SDO in the trace (0: not seen)
  std::int64_t producer_set_ns = 0;
};

struct BusStats {
  std::string name;
  drivers::BusTiming timing;
  std::uint64_t frames = 0;
  std::uint64_t syncs = 0;
  std::int64_t last_sync = -1;
  Series sync_intervals;
  drivers::LoadWindows load_windows{kLoadWindowNs};
  std::vector<double> load;  // per window (load_windows.finish)
  std::uint64_t error_frames = 0;
  drivers::BusCondition worst = drivers::BusCondition::kUnknown;
  std::vector<Event> errors;
  // RPDO coherence in the current SYNC window.
  std::uint64_t window_mask = 0;
  bool window_dup = false;
  std::uint64_t expected_mask = 0;  // joints of this bus that sent an RPDO1 at all
  std::uint64_t cycles = 0;         // windows with setpoints
  std::uint64_t split = 0;          // windows with some but not all, or one twice
  std::vector<Event> splits;
};

//! drivers::exact_wire_time_ns of classic frames, remembered: CANopen traces repeat many
//! frames bit for bit (SYNC, heartbeats, steady setpoints: half of examples/robot-1khz.log),
//! and the exact length (CRC, stuff bits) costs more than the rest of a frame's report.
class WireTimes {
 public:
  explicit WireTimes(const drivers::BusTiming& timing) : timing_(timing) {
    for (std::uint32_t n = 0; n < ns_of_bits_.size(); ++n)
      ns_of_bits_[n] = drivers::bits_to_ns({n, 0}, timing);
  }
  std::int64_t operator()(const drivers::CanFrame& f) {
    if (f.fd() || f.error() || f.len > 8) return ns(drivers::exact_bits(f));
    std::uint64_t data = 0;
    std::memcpy(&data, f.data.data(), 8);  // bytes past len are zero
    const std::uint64_t meta = (std::uint64_t{f.id} << 24U) | (std::uint64_t{f.flags} << 16U) |
                               (std::uint64_t{f.len} << 8U) | f.len8_dlc;
    const std::uint64_t h = (data * 0x9E3779B97F4A7C15ULL) ^ (meta * 0xC2B2AE3D27D4EB4FULL);
    Slot& s = slots_[h >> 52U];
    if (s.ns >= 0 && s.data == data && s.meta == meta) return s.ns;
    s = {data, meta, ns(drivers::exact_bits(f))};
    return s.ns;
  }

 private:
  struct Slot {
    std::uint64_t data = 0;
    std::uint64_t meta = 0;
    std::int64_t ns = -1;
  };
  std::int64_t ns(const drivers::FrameBits& b) const {
    if (b.data == 0 && b.nominal < ns_of_bits_.size()) return ns_of_bits_[b.nominal];
    return drivers::bits_to_ns(b, timing_);
  }
  drivers::BusTiming timing_;
  std::array<std::int64_t, 256> ns_of_bits_{};
  std::vector<Slot> slots_ = std::vector<Slot>(4096);
};


std::string at(std::int64_t t_ns, std::int64_t t0) {
  char b[32];
  std::snprintf(b, sizeof b, "%10.6f s", static_cast<double>(t_ns - t0) * 1e-9);
  return b;
}

void add_event(std::vector<Event>& v, std::int64_t t, std::string text) {
  v.push_back({t, std::move(text)});
}

void print_events(std::FILE* out, const char* indent, const std::vector<Event>& v, std::int64_t t0,
                  std::size_t max) {
  for (std::size_t i = 0; i < v.size(); ++i) {
    if (i == max) {
      std::fprintf(out, "%s... %zu more\n", indent, v.size() - max);
      break;
    }
    std::fprintf(out, "%s%s  %s\n", indent, at(v[i].t_ns, t0).c_str(), v[i].text.c_str());
  }
}

std::string_view condition_text(drivers::BusCondition c) {
  switch (c) {
    case drivers::BusCondition::kBusOff:
      return "bus-off";
    case drivers::BusCondition::kErrorPassive:
      return "error-passive";
    case drivers::BusCondition::kWarning:
      return "warning";
    case drivers::BusCondition::kActive:
      return "error-active";
    case drivers::BusCondition::kUnknown:
      break;
  }
  return "not reported";
}

// Worse = smaller enum value (bus-off first), unknown the least informative.
bool worse(drivers::BusCondition a, drivers::BusCondition b) {
  if (b == drivers::BusCondition::kUnknown) return a != b;
  return a != drivers::BusCondition::kUnknown && static_cast<int>(a) < static_cast<int>(b);
}

std::string csv_text(std::string_view s) {
  std::string q = "\"";
  for (char c : s) q += c == '"' ? std::string("\"\"") : std::string(1, c);
  return q + "\"";
}

std::string fixed(double v, int decimals) {
  char b[64];
  std::snprintf(b, sizeof b, "%.*f", decimals, v);
  return b;
}

// --out DIR: the summary (summary.txt) and the series behind it as CSV, each written
// atomically, for scripts/plot_trace_report.py (PNG plots and one self-contained HTML page).
template <class Print>
void write_outputs(const ReportOptions& o, const std::vector<BusStats>& buses,
                   const std::vector<NodeStats>& nodes, const std::vector<Event>& nmt,
                   std::int64_t t0, const Print& print) {
  namespace fs = std::filesystem;
  const fs::path dir(o.out);
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) throw UserError("--out " + o.out + ": cannot create the folder: " + ec.message());
  char* buf = nullptr;
  std::size_t len = 0;
  std::FILE* mem = ::open_memstream(&buf, &len);
  if (mem == nullptr) throw UserError("--out: no memory for the summary");
  print(mem);
  std::fclose(mem);
  const std::string summary(buf, len);
  std::free(buf);
  io::write_file_atomically((dir / "summary.txt").string(), summary);
  const auto s_of = [t0](std::int64_t t) { return fixed(static_cast<double>(t - t0) * 1e-9, 6); };
  std::string sync = "bus,interval_us\n";
  std::string load = "bus,t_s,load\n";
  for (const BusStats& b : buses) {
    for (const std::int64_t d : b.sync_intervals.values())
      sync += csv_text(b.name) + "," + fixed(static_cast<double>(d) * 1e-3, 3) + "\n";
    for (std::size_t i = 0; i < b.load.size(); ++i)
      load += csv_text(b.name) + "," +
              s_of(b.load_windows.start_ns() + static_cast<std::int64_t>(i) * kLoadWindowNs) +
              "," +
              fixed(b.load[i], 5) + "\n";
  }
  std::string lat = "node,latency_us\n";
  std::string states = "node,t_s,state\n";
  std::string events = "kind,who,t_s,text\n";
  for (const NodeStats& n : nodes) {
    for (const std::int64_t d : n.latency_ns.values())
      lat += csv_text(n.name) + "," + fixed(static_cast<double>(d) * 1e-3, 3) + "\n";
    for (const Event& e : n.states)
      states += csv_text(n.name) + "," + s_of(e.t_ns) + "," +
                csv_text(e.text.substr(0, e.text.find(" ("))) + "\n";
    for (const Event& e : n.emcy)
      events += "EMCY," + csv_text(n.name) + "," + s_of(e.t_ns) + "," + csv_text(e.text) + "\n";
    for (const Event& e : n.nmt_states)
      events += "heartbeat state," + csv_text(n.name) + "," + s_of(e.t_ns) + "," +
                csv_text(e.text) + "\n";
  }
  for (const BusStats& b : buses) {
    for (const Event& e : b.splits)
      events +=
          "split cycle," + csv_text(b.name) + "," + s_of(e.t_ns) + "," + csv_text(e.text) + "\n";
    for (const Event& e : b.errors)
      events +=
          "error frame," + csv_text(b.name) + "," + s_of(e.t_ns) + "," + csv_text(e.text) + "\n";
  }
  for (const Event& e : nmt) events += "NMT,master," + s_of(e.t_ns) + "," + csv_text(e.text) + "\n";
  io::write_file_atomically((dir / "sync_intervals.csv").string(), sync);
  io::write_file_atomically((dir / "bus_load.csv").string(), load);
  io::write_file_atomically((dir / "tpdo_latency.csv").string(), lat);
  io::write_file_atomically((dir / "cia402_states.csv").string(), states);
  io::write_file_atomically((dir / "events.csv").string(), events);
  std::printf(
      "\nwrote %s: summary.txt and the series as CSV (plots and HTML: /usr/bin/python3 "
      "scripts/plot_trace_report.py %s)\n",
      o.out.c_str(), o.out.c_str());
}

void run_report(const ReportOptions& o) {
  const config::RobotConfig cfg = config::load_robot_config(o.config);
  const rt::FrameDirectory dir = rt::make_frame_directory(cfg);
  drivers::ReadOptions ro;
  ro.skip_bad = o.skip_bad;
  drivers::TraceFormat format = drivers::TraceFormat::kCandump;
  const std::vector<std::string> names = trace_bus_names(cfg, o.bus_map, o.config);
  std::vector<std::size_t> bus_of;  // trace interface → bus, as the interfaces appear
  std::size_t entries = 0;

  std::vector<BusStats> buses(cfg.buses.size());
  std::vector<WireTimes> wire;  // per bus
  for (std::size_t b = 0; b < buses.size(); ++b) {
    buses[b].name = cfg.buses[b].name + " (" + names[b] + ")";
    buses[b].timing = {cfg.buses[b].bitrate, cfg.buses[b].fd_data_bitrate};
    wire.emplace_back(buses[b].timing);
    buses[b].sync_intervals.keep_values(!o.out.empty());  // for sync_intervals.csv
  }
  std::vector<NodeStats> nodes;
  for (const auto& j : cfg.joints)
    nodes.push_back({.name = j.name, .bus = cfg.bus_index(j.bus), .node = j.node});
  if (cfg.imu)
    nodes.push_back(
        {.name = "imu", .bus = cfg.bus_index(cfg.imu->bus), .node = cfg.imu->node, .drive = false});
  for (NodeStats& n : nodes) n.latency_ns.keep_values(!o.out.empty());  // for tpdo_latency.csv
  auto node_of = [&](const rt::FrameKey& k) -> NodeStats* {
    if (k.device == rt::kImuDevice) return cfg.imu ? &nodes.back() : nullptr;
    return k.device < cfg.joints.size() ? &nodes[k.device] : nullptr;
  };

  std::vector<Event> nmt;
  std::map<std::pair<std::size_t, std::uint8_t>, std::uint64_t> unknown_heartbeats;
  // The master's heartbeat, per bus.
  std::vector<std::uint64_t> master_beats(cfg.buses.size(), 0);
  std::vector<std::int64_t> master_last(cfg.buses.size(), -1);
  std::vector<Series> master_gaps(cfg.buses.size());
  std::uint64_t unmapped = 0;
  std::uint64_t unknown_ifaces = 0;
  std::int64_t t0 = -1;
  std::int64_t t_last = 0;
  const double period_ns = cfg.control_period_us * 1e3;

  // Streamed: the entries are never all in memory.
  const auto batch = [&](const drivers::CandumpLog& log) {
    entries += log.entries.size();
    if (bus_of.size() != log.interfaces.size())
      bus_of = drivers::buses_of_interfaces(log.interfaces, names);
    for (const drivers::LogEntry& e : log.entries) {
      if (e.kind != drivers::LogEntry::Kind::kFrame) continue;
      const std::int64_t t = e.t_ns();
      if (t0 < 0) t0 = t;
      t_last = std::max(t_last, t);
      const std::size_t b = bus_of[e.iface];
      if (b >= buses.size()) {
        ++unknown_ifaces;
        continue;
      }
      BusStats& bus = buses[b];
      const drivers::CanFrame& f = e.frame;
      ++bus.frames;
      // Bus load per window (a frame before the bus's first one or days after it: in none).
      bus.load_windows.add(t, wire[b](f));
      if (f.error()) {
        ++bus.error_frames;
        const drivers::ErrorFrameInfo info = drivers::decode_error_frame(f);
        if (worse(info.condition, bus.worst)) bus.worst = info.condition;
        add_event(bus.errors, t, drivers::describe_error_frame(info));
        continue;
      }
      const rt::FrameKey k = dir.lookup(b, f.id, f.extended());
      NodeStats* n = node_of(k);
      switch (k.role) {
        case rt::FrameRole::kSync: {
          ++bus.syncs;
          if (bus.last_sync >= 0) bus.sync_intervals.add(t - bus.last_sync);
          bus.last_sync = t;
          // Close the RPDO window.
          if (bus.window_mask != 0) {
            ++bus.cycles;
            if (bus.window_mask != bus.expected_mask || bus.window_dup) {
              ++bus.split;
              std::string which;
              for (std::size_t j = 0; j < cfg.joints.size() && j < 64; ++j)
                if ((bus.expected_mask >> j & 1U) != 0 && (bus.window_mask >> j & 1U) == 0)
                  which += (which.empty() ? "" : ", ") + cfg.joints[j].name;
              add_event(bus.splits, t,
                        bus.window_dup ? "a setpoint twice in one SYNC window (split cycle)"
                                       : "setpoints of " + which + " missing from this SYNC window");
            }
          }
          bus.window_mask = 0;
          bus.window_dup = false;
          break;
        }
        case rt::FrameRole::kDriveRpdo1:
          if (k.device < 64) {
            const std::uint64_t bit = std::uint64_t{1} << k.device;
            if ((bus.window_mask & bit) != 0) bus.window_dup = true;
            bus.window_mask |= bit;
            bus.expected_mask |= bit;
          }
          break;
        case rt::FrameRole::kDriveTpdo1: {
          co::DriveTpdo1 p;
          if (n == nullptr || co::decode_drive_tpdo1(f, p) != co::PdoStatus::kOk) {
            ++unmapped;
            break;
          }
          ++n->statuswords;
          const auto s = static_cast<int>(co::decode_statusword(p.statusword));
          if (s != n->last_state) {
            char sw[16];
            std::snprintf(sw, sizeof sw, "0x%04X", p.statusword);
            add_event(n->states, t,
                      std::string(co::to_string(co::decode_statusword(p.statusword))) +
                          " (statusword " + sw + ", TPDO1)");
            n->last_state = s;
          }
          if (bus.last_sync >= 0 && static_cast<double>(t - bus.last_sync) < period_ns)
            n->latency_ns.add(t - bus.last_sync);
          break;
        }
        case rt::FrameRole::kSdoResponse:
          // Expedited upload reply of 0x6041: 4x 41 60 00 <lo> <hi>.
          if (n != nullptr && f.len == 8 && (f.data[0] & 0xE3U) == 0x43U && f.data[1] == 0x41 &&
              f.data[2] == 0x60 && f.data[3] == 0) {
            const auto sw = static_cast<std::uint16_t>(f.data[4] | f.data[5] << 8U);
            const auto s = static_cast<int>(co::decode_statusword(sw));
            ++n->statuswords;
            if (s != n->last_state) {
              char b16[16];
              std::snprintf(b16, sizeof b16, "0x%04X", sw);
              add_event(n->states, t,
                        std::string(co::to_string(co::decode_statusword(sw))) + " (statusword " +
                            b16 + ", SDO)");
              n->last_state = s;
            }
          }
          break;
        case rt::FrameRole::kSdoRequest:
          // Expedited download of 0x1017 (2 bytes: 2B 17 10 00 <lo> <hi>).
          if (n != nullptr && f.len == 8 && f.data[0] == 0x2B && f.data[1] == 0x17 &&
              f.data[2] == 0x10 && f.data[3] == 0) {
            n->producer_ms = static_cast<std::uint32_t>(f.data[4] | f.data[5] << 8U);
            n->producer_set_ns = t;
          }
          break;
        case rt::FrameRole::kEmcy: {
          co::Emcy em;
          if (n != nullptr && co::decode_emcy(f, em) == co::EmcyStatus::kOk) {
            add_event(n->emcy, t, co::describe_emcy(em));
          } else {
            ++unmapped;
          }
          break;
        }
        case rt::FrameRole::kHeartbeat: {
          std::uint8_t node = 0;
          co::NmtState st{};
          if (n == nullptr || !co::decode_heartbeat(f, node, st)) {
            ++unmapped;
            break;
          }
          if (n->beats > 0) n->beat_gaps.add(t - n->last_beat);
          ++n->beats;
          n->last_beat = t;
          if (st != n->nmt) {
            add_event(n->nmt_states, t, std::string(co::to_string(st)));
            n->nmt = st;
          }
          break;
        }
        case rt::FrameRole::kNmt: {
          co::NmtRequest r;
          if (co::decode_nmt(f, r)) {
            add_event(
                nmt, t,
                std::string(co::to_string(r.command)) + " to " +
                    (r.node == 0 ? std::string("all nodes") : "node " + std::to_string(r.node)) +
                    " on " + cfg.buses[b].name);
          } else {
            ++unmapped;
          }
          break;
        }
        case rt::FrameRole::kUnknown:
        case rt::FrameRole::kMasterHeartbeat:
        case rt::FrameRole::kDeviceOther:
        case rt::FrameRole::kForeignNode: {
          std::uint8_t node = 0;
          co::NmtState st{};
          if (co::decode_heartbeat(f, node, st)) {
            if (node == cfg.master.node) {
              if (master_last[b] >= 0) master_gaps[b].add(t - master_last[b]);
              master_last[b] = t;
              ++master_beats[b];
            } else {
              ++unknown_heartbeats[{b, node}];
            }
            break;
          }
          ++unmapped;
          break;
        }
        default:
          break;
      }
    }
  };
  const drivers::CandumpLog log = drivers::stream_trace_file(o.file, batch, ro, &format);
  if (log.bad_lines > 0)
    std::fprintf(stderr, "ilcan: %s: skipped %zu malformed line(s)\n", o.file.c_str(),
                 log.bad_lines);

  if (t0 < 0) t0 = 0;
  // The last window is partial: its busy time over its own span (dropped when under 10 ms,
  // too short to say anything).
  for (BusStats& bus : buses) bus.load = bus.load_windows.finish(10'000'000);
  const auto print = [&](std::FILE* out) {
    std::fprintf(out, "trace report: %s (%s), %zu entries, %.3f s, configuration %s\n",
                 o.file.c_str(), std::string(drivers::trace_format_name(format)).c_str(),
                 entries, static_cast<double>(t_last - t0) * 1e-9, o.config.c_str());
    std::fputs(
        time_steps_warning(o.file, log.time_steps, ": intervals below are not reliable").c_str(),
        out);
    if (unknown_ifaces > 0)
      std::fprintf(
          out, "note: %" PRIu64 " frame(s) on interfaces that are no configured bus (see --bus)\n",
          unknown_ifaces);

    for (const BusStats& bus : buses) {
      std::fprintf(out, "\nbus %s: %" PRIu64 " frames\n", bus.name.c_str(), bus.frames);
      if (bus.sync_intervals.empty()) {
        std::fprintf(out, "  SYNC: %" PRIu64 " frame(s), no period\n", bus.syncs);
      } else {
        const auto sync = bus.sync_intervals.bins();
        const std::uint64_t ns = bus.sync_intervals.size();
        // |dt - T| as bins (ascending after the sort).
        std::vector<drivers::ValueHistogram::Bin> absdev;
        for (const auto& b : sync) {
          const std::int64_t d = minus_period(b.value, static_cast<std::int64_t>(period_ns));
          absdev.push_back({d < 0 ? -d : d, b.count, 0, 0});
        }
        std::sort(absdev.begin(), absdev.end(),
                  [](const auto& a, const auto& b) { return a.value < b.value; });
        std::fprintf(out,
                     "  SYNC: %" PRIu64
                     " frames, period median %.1f us (configured %u us), jitter "
                     "|dt - T| p50 %.1f us, p99 %.1f us, max %.1f us\n",
                     bus.syncs, percentile(sync, ns, 0.5) * 1e-3, cfg.control_period_us,
                     percentile(absdev, ns, 0.5) * 1e-3, percentile(absdev, ns, 0.99) * 1e-3,
                     percentile(absdev, ns, 1.0) * 1e-3);
        // Histogram of dt - T in 10 us bins, clamped to +-100 us.
        std::array<std::uint64_t, 22> hist{};
        for (const auto& b : sync) {
          const std::int64_t d = minus_period(b.value, static_cast<std::int64_t>(period_ns));
          const long bin = std::clamp(
              static_cast<long>(std::floor(static_cast<double>(d) / 10'000.0)), -11L, 10L);
          hist[static_cast<std::size_t>(bin + 11)] += b.count;
        }
        const std::uint64_t peak = *std::max_element(hist.begin(), hist.end());
        std::fprintf(out, "  SYNC jitter histogram (dt - T, 10 us bins):\n");
        for (std::size_t i = 0; i < hist.size(); ++i) {
          if (hist[i] == 0) continue;
          const long lo = (static_cast<long>(i) - 11) * 10;
          const int bar = static_cast<int>(
              std::lround(40.0 * static_cast<double>(hist[i]) / static_cast<double>(peak)));
          std::fprintf(out, "    %s%5ld..%-5ld us %8" PRIu64 " %s\n",
                       i == 0 ? "<" : (i == 21 ? ">" : " "), lo, lo + 10, hist[i],
                       std::string(static_cast<std::size_t>(std::max(bar, 1)), '#').c_str());
        }
        std::size_t fast = 0;
        for (const auto& b : sync)
          if (static_cast<double>(b.value) < 0.5 * period_ns) fast += b.count;
        if (fast > ns / 10)
          std::fprintf(
              out,
              "  SECOND MASTER? %zu of %zu SYNC intervals are shorter than half the period "
              "(two SYNC producers)\n",
              fast, static_cast<std::size_t>(ns));
      }
      if (!bus.load.empty()) {
        double mean = 0;
        double mx = 0;
        std::size_t imax = 0;
        for (std::size_t i = 0; i < bus.load.size(); ++i) {
          mean += bus.load[i];
          if (bus.load[i] > mx) {
            mx = bus.load[i];
            imax = i;
          }
        }
        mean /= static_cast<double>(bus.load.size());
        std::fprintf(
            out, "  load (exact wire time, 100 ms windows): mean %.1f %%, max %.1f %% at %s\n",
            100 * mean, 100 * mx,
            at(bus.load_windows.start_ns() + static_cast<std::int64_t>(imax) * kLoadWindowNs, t0)
                .c_str());
      }
      if (bus.load_windows.outside() > 0)
        std::fprintf(out,
                     "  load: %" PRIu64 " frame(s) in no window, not counted: %" PRIu64
                     " before the bus's first frame (time going back), %" PRIu64
                     " %.1f h or more after it\n",
                     bus.load_windows.outside(), bus.load_windows.before(),
                     bus.load_windows.outside() - bus.load_windows.before(),
                     static_cast<double>(drivers::LoadWindows::kMaxWindows) *
                         static_cast<double>(kLoadWindowNs) / 3.6e12);
      std::fprintf(
          out, "  RPDO coherence: %" PRIu64 " SYNC window(s) with setpoints, %" PRIu64 " split%s\n",
          bus.cycles, bus.split, bus.split ? ":" : "");
      print_events(out, "    ", bus.splits, t0, o.max_events);
      std::fprintf(out, "  error frames: %" PRIu64 "%s%s\n", bus.error_frames,
                   bus.error_frames ? ", worst bus state " : "",
                   bus.error_frames ? std::string(condition_text(bus.worst)).c_str() : "");
      print_events(out, "    ", bus.errors, t0, o.max_events);
    }

    for (const NodeStats& n : nodes) {
      std::fprintf(out, "\nnode %s (node %u on %s)\n", n.name.c_str(), n.node,
                   n.bus < buses.size() ? buses[n.bus].name.c_str() : "?");
      if (n.drive) {
        std::fprintf(out, "  CiA 402 states (%" PRIu64 " statuswords):%s\n", n.statuswords,
                     n.states.empty() ? " none seen" : "");
        print_events(out, "    ", n.states, t0, o.max_events);
        const auto lat = n.latency_ns.bins();
        const std::uint64_t nl = n.latency_ns.size();
        if (nl != 0)
          std::fprintf(
              out,
              "  SYNC -> TPDO1 latency: min %.1f us, p50 %.1f us, p99 %.1f us, max %.1f us "
              "(%zu)\n",
              percentile(lat, nl, 0) * 1e-3, percentile(lat, nl, 0.5) * 1e-3,
              percentile(lat, nl, 0.99) * 1e-3, percentile(lat, nl, 1) * 1e-3,
              static_cast<std::size_t>(nl));
      }
      std::fprintf(out, "  EMCY: %zu%s\n", n.emcy.size(), n.emcy.empty() ? "" : ":");
      print_events(out, "    ", n.emcy, t0, o.max_events);
      if (n.beats == 0) {
        std::fprintf(out, "  heartbeat: none seen\n");
      } else {
        const auto gaps = n.beat_gaps.bins();
        const std::uint64_t ng = n.beat_gaps.size();
        const double expect_ms =
            n.producer_ms != 0 ? n.producer_ms : percentile(gaps, ng, 0.5) * 1e-6;
        std::size_t late = 0;
        for (const auto& g : gaps)
          if (expect_ms > 0 && static_cast<double>(g.value) * 1e-6 > 1.5 * expect_ms)
            late += g.count;
        std::fprintf(out,
                     "  heartbeat: %" PRIu64
                     " beats, max gap %.1f ms against %.0f ms %s; %zu gap(s) "
                     "> 1.5x\n",
                     n.beats, percentile(gaps, ng, 1) * 1e-6, expect_ms,
                     n.producer_ms != 0 ? "(0x1017 written by SDO)"
                                        : "(the median: 0x1017 not in the trace)",
                     late);
        std::fprintf(out, "  NMT states:");
        for (const Event& ev : n.nmt_states)
          std::fprintf(out, " %s at %s;", ev.text.c_str(), at(ev.t_ns, t0).c_str());
        std::fprintf(out, "\n");
      }
    }

    std::fprintf(out, "\nNMT commands: %zu%s\n", nmt.size(), nmt.empty() ? "" : ":");
    print_events(out, "  ", nmt, t0, o.max_events);
    bool second = false;
    for (std::size_t b = 0; b < buses.size(); ++b) {
      const auto mg = master_gaps[b].bins();
      const std::uint64_t nm = master_gaps[b].size();
      std::fprintf(out, "master (node %u) on %s: %" PRIu64 " heartbeat(s)", cfg.master.node,
                   buses[b].name.c_str(), master_beats[b]);
      if (!master_gaps[b].empty())
        std::fprintf(out, ", period median %.1f ms (configured %u ms)",
                     percentile(mg, nm, 0.5) * 1e-6, cfg.master.heartbeat_ms);
      std::fprintf(out, "\n");
      if (!master_gaps[b].empty() &&
          percentile(mg, nm, 0.5) * 1e-6 < 0.5 * cfg.master.heartbeat_ms) {
        std::fprintf(out,
                     "SECOND MASTER? on %s the master's heartbeat comes at more than twice its "
                     "configured rate (two producers with node id %u)\n",
                     cfg.buses[b].name.c_str(), cfg.master.node);
        second = true;
      }
    }
    for (const auto& [key, count] : unknown_heartbeats) {
      std::fprintf(out,
                   "SECOND MASTER? node %u heartbeats on %s (%" PRIu64
                   "): not a configured device or the master\n",
                   key.second, cfg.buses[key.first].name.c_str(), count);
      second = true;
    }
    if (!second) std::fprintf(out, "second master: none seen\n");
    if (unmapped > 0)
      std::fprintf(
          out, "note: %" PRIu64 " frame(s) not part of the configuration or of the wrong length\n",
          unmapped);
  };
  print(stdout);
  if (!o.out.empty()) write_outputs(o, buses, nodes, nmt, t0, print);
}

}  // namespace

void add_trace_report_command(CLI::App& trace) {
  static ReportOptions o;
  auto* cmd = trace.add_subcommand(
      "report",
      "What a CANopen trace says, read passively with a robot configuration: per node the CiA 402 "
      "state timeline, EMCYs with their text, heartbeat health; NMT commands and a second master; "
      "per bus SYNC jitter, SYNC->TPDO latency, RPDO coherence (split cycles), bus load and "
      "error frames.");
  cmd->add_option("file", o.file, "trace file (candump log, .asc or .trc)")
      ->required()
      ->check(CLI::ExistingFile);
  cmd->add_option("-c,--config", o.config, "robot configuration YAML")
      ->required()
      ->check(CLI::ExistingFile);
  cmd->add_option("--bus", o.bus_map,
                  "trace interfaces of the configured buses, in configuration order "
                  "(e.g. vcan0,vcan1,vcan2); default: the configured interface names");
  cmd->add_option("--max-events", o.max_events, "list at most this many events of each kind")
      ->capture_default_str();
  cmd->add_flag("--skip-bad", o.skip_bad, "skip and count malformed lines instead of failing");
  cmd->add_option("--out", o.out,
                  "also write the summary and its series (CSV) into this folder, for "
                  "scripts/plot_trace_report.py (PNG plots, one self-contained HTML page)");
  cmd->callback([] { run_report(o); });
}

}  // namespace ilcan::app
