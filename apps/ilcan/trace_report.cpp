// ilcan trace report -c CONFIG FILE — what a CAN engineer looks for in a CANopen trace, read
// passively: the analysis is drivers::TraceReportBuilder (drivers/trace_report.hpp), fed batch
// by batch as the trace streams; this file parses the options, prints the report and writes
// --out's summary and CSV series.
#include "ilcan/drivers/trace_report.hpp"

#include <algorithm>
#include <array>
#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include "commands.hpp"
#include "ilcan/config/robot_config.hpp"
#include "ilcan/drivers/load_windows.hpp"
#include "ilcan/drivers/trace_formats.hpp"
#include "ilcan/io/atomic_file.hpp"
#include "ilcan/rt/trace_report_setup.hpp"
#include "trace_buses.hpp"
#include "trace_time_steps.hpp"

namespace ilcan::app {
namespace {

namespace d = drivers;

struct ReportOptions {
  std::string config;
  std::string file;
  std::string bus_map;
  bool skip_bad = false;
  std::size_t max_events = 12;
  std::string out;  // --out DIR
};

constexpr std::int64_t kLoadWindowNs = d::LoadReport::kWindowNs;

std::string at(std::int64_t t_ns, std::int64_t t0) {
  char b[32];
  std::snprintf(b, sizeof b, "%10.6f s", static_cast<double>(t_ns - t0) * 1e-9);
  return b;
}

void print_events(std::FILE* out, const char* indent, const std::vector<d::TraceEvent>& v,
                  std::int64_t t0, std::size_t max) {
  for (std::size_t i = 0; i < v.size(); ++i) {
    if (i == max) {
      std::fprintf(out, "%s... %zu more\n", indent, v.size() - max);
      break;
    }
    std::fprintf(out, "%s%s  %s\n", indent, at(v[i].t_ns, t0).c_str(), v[i].text.c_str());
  }
}

std::string_view condition_text(d::BusCondition c) {
  switch (c) {
    case d::BusCondition::kBusOff:
      return "bus-off";
    case d::BusCondition::kErrorPassive:
      return "error-passive";
    case d::BusCondition::kWarning:
      return "warning";
    case d::BusCondition::kActive:
      return "error-active";
    case d::BusCondition::kUnknown:
      break;
  }
  return "not reported";
}

// "can0 (vcan0)": the configured bus and the trace interface it was read from.
std::string bus_label(const d::BusReport& b) { return b.name + " (" + b.interface + ")"; }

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

double us(std::int64_t ns) { return static_cast<double>(ns) * 1e-3; }
double ms(std::int64_t ns) { return static_cast<double>(ns) * 1e-6; }

void print_bus(std::FILE* out, const ReportOptions& o, const d::BusReport& bus,
               std::uint32_t period_us, std::int64_t t0) {
  std::fprintf(out, "\nbus %s: %" PRIu64 " frames\n", bus_label(bus).c_str(), bus.frames);
  const d::SyncReport& sync = bus.sync;
  if (sync.intervals.count == 0) {
    std::fprintf(out, "  SYNC: %" PRIu64 " frame(s), no period\n", sync.frames);
  } else {
    std::fprintf(out,
                 "  SYNC: %" PRIu64
                 " frames, period median %.1f us (configured %u us), jitter "
                 "|dt - T| p50 %.1f us, p99 %.1f us, max %.1f us\n",
                 sync.frames, us(sync.intervals.p50), period_us, us(sync.jitter_p50),
                 us(sync.jitter_p99), us(sync.jitter_max));
    const std::uint64_t peak = *std::max_element(sync.histogram.begin(), sync.histogram.end());
    std::fprintf(out, "  SYNC jitter histogram (dt - T, 10 us bins):\n");
    for (std::size_t i = 0; i < sync.histogram.size(); ++i) {
      if (sync.histogram[i] == 0) continue;
      const long lo = (static_cast<long>(i) - 11) * 10;
      const int bar = static_cast<int>(
          std::lround(40.0 * static_cast<double>(sync.histogram[i]) / static_cast<double>(peak)));
      std::fprintf(out, "    %s%5ld..%-5ld us %8" PRIu64 " %s\n",
                   i == 0 ? "<" : (i == 21 ? ">" : " "), lo, lo + 10, sync.histogram[i],
                   std::string(static_cast<std::size_t>(std::max(bar, 1)), '#').c_str());
    }
    if (sync.second_producer)
      std::fprintf(out,
                   "  SECOND MASTER? %zu of %zu SYNC intervals are shorter than half the period "
                   "(two SYNC producers)\n",
                   static_cast<std::size_t>(sync.fast),
                   static_cast<std::size_t>(sync.intervals.count));
  }
  const d::LoadReport& load = bus.load;
  if (!load.windows.empty())
    std::fprintf(
        out, "  load (exact wire time, 100 ms windows): mean %.1f %%, max %.1f %% at %s\n",
        100 * load.mean, 100 * load.max,
        at(load.start_ns + static_cast<std::int64_t>(load.max_window) * kLoadWindowNs, t0).c_str());
  if (load.outside > 0)
    std::fprintf(out,
                 "  load: %" PRIu64 " frame(s) in no window, not counted: %" PRIu64
                 " before the bus's first frame (time going back), %" PRIu64
                 " %.1f h or more after it\n",
                 load.outside, load.before, load.outside - load.before,
                 static_cast<double>(d::LoadWindows::kMaxWindows) *
                     static_cast<double>(kLoadWindowNs) / 3.6e12);
  std::fprintf(out,
               "  RPDO coherence: %" PRIu64 " SYNC window(s) with setpoints, %" PRIu64 " split%s\n",
               bus.rpdo_cycles, bus.split_cycles, bus.split_cycles ? ":" : "");
  print_events(out, "    ", bus.splits, t0, o.max_events);
  std::fprintf(out, "  error frames: %" PRIu64 "%s%s\n", bus.error_frames,
               bus.error_frames ? ", worst bus state " : "",
               bus.error_frames ? std::string(condition_text(bus.worst)).c_str() : "");
  print_events(out, "    ", bus.errors, t0, o.max_events);
}

void print_node(std::FILE* out, const ReportOptions& o, const d::NodeReport& n,
                const std::vector<d::BusReport>& buses, std::int64_t t0) {
  std::fprintf(out, "\nnode %s (node %u on %s)\n", n.name.c_str(), n.node,
               n.bus < buses.size() ? bus_label(buses[n.bus]).c_str() : "?");
  if (n.drive) {
    std::fprintf(out, "  CiA 402 states (%" PRIu64 " statuswords):%s\n", n.statuswords,
                 n.states.empty() ? " none seen" : "");
    print_events(out, "    ", n.states, t0, o.max_events);
    const d::TraceSeries& lat = n.latency;
    if (lat.count != 0)
      std::fprintf(out,
                   "  SYNC -> TPDO1 latency: min %.1f us, p50 %.1f us, p99 %.1f us, max %.1f us "
                   "(%zu)\n",
                   us(lat.min), us(lat.p50), us(lat.p99), us(lat.max),
                   static_cast<std::size_t>(lat.count));
  }
  std::fprintf(out, "  EMCY: %zu%s\n", n.emcy.size(), n.emcy.empty() ? "" : ":");
  print_events(out, "    ", n.emcy, t0, o.max_events);
  if (n.beats == 0) {
    std::fprintf(out, "  heartbeat: none seen\n");
    return;
  }
  std::fprintf(
      out,
      "  heartbeat: %" PRIu64
      " beats, max gap %.1f ms against %.0f ms %s; %zu gap(s) "
      "> 1.5x\n",
      n.beats, ms(n.beat_gaps.max), n.expected_beat_ms,
      n.expected_from_sdo ? "(0x1017 written by SDO)" : "(the median: 0x1017 not in the trace)",
      static_cast<std::size_t>(n.late_beats));
  std::fprintf(out, "  NMT states:");
  for (const d::TraceEvent& ev : n.nmt_states)
    std::fprintf(out, " %s at %s;", ev.text.c_str(), at(ev.t_ns, t0).c_str());
  std::fprintf(out, "\n");
}

void print_report(std::FILE* out, const ReportOptions& o, const config::RobotConfig& cfg,
                  const d::TraceReport& r, d::TraceFormat format, const d::TimeSteps& steps) {
  const std::int64_t t0 = r.t0_ns;
  std::fprintf(out, "trace report: %s (%s), %zu entries, %.3f s, configuration %s\n",
               o.file.c_str(), std::string(d::trace_format_name(format)).c_str(),
               static_cast<std::size_t>(r.entries), static_cast<double>(r.t_last_ns - t0) * 1e-9,
               o.config.c_str());
  std::fputs(time_steps_warning(o.file, steps, ": intervals below are not reliable").c_str(), out);
  if (r.unknown_interface_frames > 0)
    std::fprintf(
        out, "note: %" PRIu64 " frame(s) on interfaces that are no configured bus (see --bus)\n",
        r.unknown_interface_frames);
  for (const d::BusReport& bus : r.buses) print_bus(out, o, bus, cfg.control_period_us, t0);
  for (const d::NodeReport& n : r.nodes) print_node(out, o, n, r.buses, t0);

  std::fprintf(out, "\nNMT commands: %zu%s\n", r.nmt.size(), r.nmt.empty() ? "" : ":");
  print_events(out, "  ", r.nmt, t0, o.max_events);
  for (const d::BusReport& bus : r.buses) {
    std::fprintf(out, "master (node %u) on %s: %" PRIu64 " heartbeat(s)", cfg.master.node,
                 bus_label(bus).c_str(), bus.master.beats);
    if (bus.master.gaps.count != 0)
      std::fprintf(out, ", period median %.1f ms (configured %u ms)", ms(bus.master.gaps.p50),
                   cfg.master.heartbeat_ms);
    std::fprintf(out, "\n");
    if (bus.master.too_fast)
      std::fprintf(out,
                   "SECOND MASTER? on %s the master's heartbeat comes at more than twice its "
                   "configured rate (two producers with node id %u)\n",
                   bus.name.c_str(), cfg.master.node);
  }
  for (const d::ForeignHeartbeat& h : r.foreign_heartbeats)
    std::fprintf(out,
                 "SECOND MASTER? node %u heartbeats on %s (%" PRIu64
                 "): not a configured device or the master\n",
                 h.node, r.buses[h.bus].name.c_str(), h.count);
  if (!r.second_master) std::fprintf(out, "second master: none seen\n");
  if (r.unmapped > 0)
    std::fprintf(
        out, "note: %" PRIu64 " frame(s) not part of the configuration or of the wrong length\n",
        r.unmapped);
}

// --out DIR: the summary (summary.txt) and the series behind it as CSV, each written
// atomically, for scripts/plot_trace_report.py (PNG plots and one self-contained HTML page).
template <class Print>
void write_outputs(const ReportOptions& o, const d::TraceReport& r, const Print& print) {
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
  const std::int64_t t0 = r.t0_ns;
  const auto s_of = [t0](std::int64_t t) { return fixed(static_cast<double>(t - t0) * 1e-9, 6); };
  std::string sync = "bus,interval_us\n";
  std::string load = "bus,t_s,load\n";
  for (const d::BusReport& b : r.buses) {
    const std::string name = csv_text(bus_label(b));
    for (const std::int64_t v : b.sync.intervals.values)
      sync += name + "," + fixed(us(v), 3) + "\n";
    for (std::size_t i = 0; i < b.load.windows.size(); ++i)
      load += name + "," + s_of(b.load.start_ns + static_cast<std::int64_t>(i) * kLoadWindowNs) +
              "," + fixed(b.load.windows[i], 5) + "\n";
  }
  std::string lat = "node,latency_us\n";
  std::string states = "node,t_s,state\n";
  std::string events = "kind,who,t_s,text\n";
  for (const d::NodeReport& n : r.nodes) {
    const std::string name = csv_text(n.name);
    for (const std::int64_t v : n.latency.values) lat += name + "," + fixed(us(v), 3) + "\n";
    for (const d::TraceEvent& e : n.states)
      states +=
          name + "," + s_of(e.t_ns) + "," + csv_text(e.text.substr(0, e.text.find(" ("))) + "\n";
    for (const d::TraceEvent& e : n.emcy)
      events += "EMCY," + name + "," + s_of(e.t_ns) + "," + csv_text(e.text) + "\n";
    for (const d::TraceEvent& e : n.nmt_states)
      events += "heartbeat state," + name + "," + s_of(e.t_ns) + "," + csv_text(e.text) + "\n";
  }
  for (const d::BusReport& b : r.buses) {
    const std::string name = csv_text(bus_label(b));
    for (const d::TraceEvent& e : b.splits)
      events += "split cycle," + name + "," + s_of(e.t_ns) + "," + csv_text(e.text) + "\n";
    for (const d::TraceEvent& e : b.errors)
      events += "error frame," + name + "," + s_of(e.t_ns) + "," + csv_text(e.text) + "\n";
  }
  for (const d::TraceEvent& e : r.nmt)
    events += "NMT,master," + s_of(e.t_ns) + "," + csv_text(e.text) + "\n";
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
  const std::vector<std::string> names = trace_bus_names(cfg, o.bus_map, o.config);
  d::TraceReportBuilder builder = rt::make_trace_report_builder(cfg, names, !o.out.empty());
  d::ReadOptions ro;
  ro.skip_bad = o.skip_bad;
  d::TraceFormat format = d::TraceFormat::kCandump;
  // Streamed: the entries are never all in memory.
  const d::CandumpLog log = d::stream_trace_file(
      o.file, [&](const d::CandumpLog& batch) { builder.add(batch); }, ro, &format);
  if (log.bad_lines > 0)
    std::fprintf(stderr, "ilcan: %s: skipped %zu malformed line(s)\n", o.file.c_str(),
                 log.bad_lines);
  const d::TraceReport report = builder.finish();
  const auto print = [&](std::FILE* out) {
    print_report(out, o, cfg, report, format, log.time_steps);
  };
  print(stdout);
  if (!o.out.empty()) write_outputs(o, report, print);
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
