// libFuzzer target for `ilcan trace report`'s analysis, drivers::TraceReportBuilder, as the app
// runs it: a trace text read as the trace commands read it (candump, ASC or TRC by its first
// bytes, malformed lines skipped), through the builder of config/default.yaml (its frame
// directory; the buses' interfaces can0..can2; every series kept, as with --out). What the
// report promises, checked against recounts over the entries:
//  - counts add up: every frame entry is on an unknown interface or in one bus, there an
//    error frame or in exactly one role; SYNCs, intervals, histogram bins, heartbeats and gaps
//    agree; split cycles <= cycles <= SYNCs;
//  - every percentile is the element of the sorted kept values it names, so within min..max;
//    the jitter figures are |dt - T| of those values (saturated), in order;
//  - SYNC -> TPDO1 latencies in [0, T); no NaN or inf in a figure printed as a number, loads
//    >= 0, at most LoadWindows::kMaxWindows windows; every event stamped within the trace's
//    frames (earliest to latest);
//  - streaming: the entries fed in two batches (the interfaces growing as the reader's do)
//    give the same report as one batch, and finish() starts the builder over.
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <string>
#include <string_view>
#include <vector>

#include "fuzz_support.hpp"
#include "ilcan/drivers/candump_log.hpp"
#include "ilcan/drivers/load_windows.hpp"
#include "ilcan/drivers/trace_formats.hpp"
#include "ilcan/drivers/trace_report.hpp"
#include "ilcan/rt/trace_report_setup.hpp"

namespace {

namespace d = ilcan::drivers;

void check(bool ok, const std::string& what) {
  if (!ok) ilcan::fuzz::broken("trace report", what);
}

d::CandumpLog parse(std::string_view text) {
  d::ReadOptions opts;
  opts.skip_bad = true;
  switch (d::detect_trace_format("fuzz", text.substr(0, 64))) {
    case d::TraceFormat::kAsc:
      return d::parse_asc(text, "fuzz", opts);
    case d::TraceFormat::kTrc:
      return d::parse_trc(text, "fuzz", opts);
    default:  // candump; any other format is fuzzed by its reader's target
      break;
  }
  return d::parse_candump(text, "fuzz", opts);
}

const std::vector<std::string>& interfaces() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> v;
    for (const auto& b : ilcan::fuzz::default_config().buses) v.push_back(b.interface);
    return v;
  }();
  return names;
}

std::int64_t nth(const std::vector<std::int64_t>& sorted, double p) {
  if (sorted.empty()) return 0;
  return sorted[static_cast<std::size_t>(std::lround(p * static_cast<double>(sorted.size() - 1)))];
}

// A series' figures are the elements of its kept values they name.
void check_series(const d::TraceSeries& s, const std::string& what) {
  check(s.values.size() == s.count, what + ": kept values vs count");
  std::vector<std::int64_t> v = s.values;
  std::sort(v.begin(), v.end());
  check(s.min == nth(v, 0) && s.p50 == nth(v, 0.5) && s.p99 == nth(v, 0.99) && s.max == nth(v, 1),
        what + ": a percentile that is not the element of the sorted values it names");
  check(s.min <= s.p50 && s.p50 <= s.p99 && s.p99 <= s.max, what + ": percentiles out of order");
}

// |dt - T|, saturated as the report does.
std::int64_t abs_dev(std::int64_t dt, std::int64_t period_ns) {
  constexpr std::int64_t kMin = std::numeric_limits<std::int64_t>::min() + 1;
  const std::int64_t d = dt < kMin + period_ns ? kMin : dt - period_ns;
  return d < 0 ? -d : d;
}

void check_events(const std::vector<d::TraceEvent>& v, std::int64_t lo, std::int64_t hi,
                  const std::string& what) {
  for (const d::TraceEvent& e : v)
    check(e.t_ns >= lo && e.t_ns <= hi && !e.text.empty(), what + ": an event outside the trace");
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  d::CandumpLog log;
  try {
    log = parse(text);
  } catch (const d::CandumpError&) {
    return 0;  // binary data: an error even with skip_bad
  }
  const auto& cfg = ilcan::fuzz::default_config();
  d::TraceReportBuilder builder = ilcan::rt::make_trace_report_builder(cfg, interfaces(), true);
  builder.add(log);
  const d::TraceReport r = builder.finish();

  // Recounts over the entries.
  std::uint64_t frames = 0;
  std::int64_t t_min = std::numeric_limits<std::int64_t>::max();
  for (const d::LogEntry& e : log.entries) {
    if (e.kind != d::LogEntry::Kind::kFrame) continue;
    ++frames;
    t_min = std::min(t_min, e.t_ns());
  }
  check(r.entries == log.entries.size(), "entries vs the log's");
  check(r.frames == frames, "frames vs a recount");
  std::uint64_t on_buses = 0;
  for (const d::BusReport& b : r.buses) on_buses += b.frames;
  check(on_buses + r.unknown_interface_frames == frames,
        "frames neither on a bus nor on an unknown interface (or twice)");
  check(r.unmapped <= frames, "more unmapped frames than frames");
  if (frames > 0) check(r.t0_ns >= t_min && r.t_last_ns >= r.t0_ns, "t0/t_last vs the frames");

  const std::int64_t period = static_cast<std::int64_t>(cfg.control_period_us) * 1000;
  bool second = false;
  std::uint64_t foreign = 0;
  check(r.buses.size() == cfg.buses.size(), "one report per bus");
  for (const d::BusReport& b : r.buses) {
    const std::string who = "bus " + b.name;
    std::uint64_t roles = 0;
    for (const std::uint64_t n : b.roles) roles += n;
    check(b.error_frames + roles == b.frames, who + ": frames not classified once");
    check(b.errors.size() == b.error_frames, who + ": error events vs error frames");
    // SYNC.
    const d::SyncReport& s = b.sync;
    check(s.frames == b.roles[static_cast<std::size_t>(d::FrameRole::kSync)], who + ": SYNCs");
    check(s.intervals.count == (s.frames > 0 ? s.frames - 1 : 0), who + ": SYNC intervals");
    check_series(s.intervals, who + " SYNC intervals");
    std::uint64_t binned = 0;
    for (const std::uint64_t n : s.histogram) binned += n;
    check(binned == s.intervals.count, who + ": histogram bins do not sum to the intervals");
    std::vector<std::int64_t> dev;
    std::uint64_t fast = 0;
    for (const std::int64_t v : s.intervals.values) {
      dev.push_back(abs_dev(v, period));
      if (2 * static_cast<double>(v) < static_cast<double>(period)) ++fast;
    }
    std::sort(dev.begin(), dev.end());
    check(s.jitter_p50 == nth(dev, 0.5) && s.jitter_p99 == nth(dev, 0.99) &&
              s.jitter_max == nth(dev, 1),
          who + ": a jitter figure that is not |dt - T| of the intervals");
    check(0 <= s.jitter_p50 && s.jitter_p50 <= s.jitter_p99 && s.jitter_p99 <= s.jitter_max,
          who + ": jitter percentiles out of order or negative");
    check(s.fast == fast, who + ": fast SYNC intervals vs a recount");
    check(s.second_producer == (s.intervals.count > 0 && s.fast > s.intervals.count / 10),
          who + ": second SYNC producer");
    // RPDO coherence.
    check(b.split_cycles <= b.rpdo_cycles && b.rpdo_cycles <= s.frames,
          who + ": split cycles <= cycles <= SYNCs");
    check(b.splits.size() == b.split_cycles, who + ": split events vs split cycles");
    // Load.
    const d::LoadReport& l = b.load;
    check(l.windows.size() <= d::LoadWindows::kMaxWindows, who + ": too many load windows");
    for (const double v : l.windows) check(std::isfinite(v) && v >= 0, who + ": a load not finite");
    check(std::isfinite(l.mean) && std::isfinite(l.max) && l.mean >= 0 &&
              l.mean <= l.max * (1 + 1e-12),
          who + ": load mean not within 0..max");
    check(l.max_window < std::max<std::size_t>(l.windows.size(), 1), who + ": max window index");
    check(l.before <= l.outside && l.outside <= b.frames, who + ": frames outside the windows");
    check(b.frames == 0 || l.start_ns >= 0, who + ": no first frame");
    // The master's heartbeat.
    check(b.master.gaps.count == (b.master.beats > 0 ? b.master.beats - 1 : 0),
          who + ": master heartbeat gaps");
    check_series(b.master.gaps, who + " master gaps");
    second = second || b.master.too_fast;
    check_events(b.splits, t_min, r.t_last_ns, who + " splits");
    check_events(b.errors, t_min, r.t_last_ns, who + " error frames");
  }
  for (std::size_t i = 0; i < r.foreign_heartbeats.size(); ++i) {
    const d::ForeignHeartbeat& h = r.foreign_heartbeats[i];
    check(h.bus < r.buses.size() && h.count > 0, "a foreign heartbeat on no bus");
    if (i > 0) {
      const d::ForeignHeartbeat& p = r.foreign_heartbeats[i - 1];
      check(p.bus < h.bus || (p.bus == h.bus && p.node < h.node), "foreign heartbeats unsorted");
    }
    foreign += h.count;
    second = true;
  }
  check(second == r.second_master, "second master vs its signs");

  std::uint64_t node_frames = 0;
  check(r.nodes.size() == cfg.joints.size() + (cfg.imu ? 1U : 0U), "one report per device");
  for (const d::NodeReport& n : r.nodes) {
    const std::string who = "node " + n.name;
    check(n.states.size() <= n.statuswords, who + ": more state changes than statuswords");
    check(n.latency.count <= n.statuswords, who + ": more latencies than statuswords");
    check_series(n.latency, who + " latency");
    for (const std::int64_t v : n.latency.values)
      check(v >= 0 && v < period, who + ": a SYNC -> TPDO1 latency outside [0, T)");
    check(n.beat_gaps.count == (n.beats > 0 ? n.beats - 1 : 0), who + ": heartbeat gaps");
    check_series(n.beat_gaps, who + " heartbeat gaps");
    check(n.late_beats <= n.beat_gaps.count, who + ": more late beats than gaps");
    check(std::isfinite(n.expected_beat_ms), who + ": expected heartbeat period not finite");
    check(n.nmt_states.size() <= n.beats, who + ": more NMT state changes than heartbeats");
    check_events(n.states, t_min, r.t_last_ns, who + " states");
    check_events(n.emcy, t_min, r.t_last_ns, who + " EMCY");
    check_events(n.nmt_states, t_min, r.t_last_ns, who + " NMT states");
    node_frames += n.beats + n.emcy.size();
  }
  check(node_frames + foreign + r.nmt.size() <= frames, "more events than frames");
  check_events(r.nmt, t_min, r.t_last_ns, "NMT");

  // Streamed: two batches, the first with the interfaces it names so far, give the same.
  if (log.entries.size() >= 2) {
    const std::size_t half = log.entries.size() / 2;
    d::CandumpLog a;
    a.entries.assign(log.entries.begin(), log.entries.begin() + static_cast<std::ptrdiff_t>(half));
    std::size_t ifaces = 0;
    for (const d::LogEntry& e : a.entries) ifaces = std::max<std::size_t>(ifaces, e.iface + 1U);
    a.interfaces.assign(log.interfaces.begin(),
                        log.interfaces.begin() +
                            static_cast<std::ptrdiff_t>(std::min(ifaces, log.interfaces.size())));
    d::CandumpLog b;
    b.entries.assign(log.entries.begin() + static_cast<std::ptrdiff_t>(half), log.entries.end());
    b.interfaces = log.interfaces;
    builder.add(a);  // the builder started over at finish()
    builder.add(b);
    check(builder.finish() == r, "two batches give another report than one");
  }
  return 0;
}
