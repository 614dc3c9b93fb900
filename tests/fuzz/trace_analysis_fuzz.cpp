// libFuzzer target for what the trace commands compute over a parsed trace, whatever its
// timestamps (a step back before a bus's first frame crashed trace report's bus-load windows;
// a jump of years sized them to gigabytes). The input is a trace text, read as the trace
// commands read it (candump, ASC or TRC by its first bytes, malformed lines skipped); then
//  - the reader's CandumpLog::time_steps agree with a recount over the frame entries, and with
//    TraceStatsBuilder's non_monotonic (which counts DROPCOUNT entries too: they carry the
//    stamp of a neighbouring frame, so the count is the same);
//  - TraceStatsBuilder (trace stats) and drivers::LoadWindows (trace report's 100 ms windows,
//    one per interface modulo 4, as the report has one per configured bus) run without UB,
//    every frame in a window or counted outside, at most kMaxWindows windows, each load
//    finite and >= 0. Memory stays bounded by libFuzzer's -rss_limit_mb.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <string_view>
#include <vector>

#include "ilcan/drivers/bus_load.hpp"
#include "ilcan/drivers/candump_log.hpp"
#include "ilcan/drivers/load_windows.hpp"
#include "ilcan/drivers/trace_formats.hpp"
#include "ilcan/drivers/trace_stats.hpp"

namespace {

namespace d = ilcan::drivers;

[[noreturn]] void broken(const char* what, unsigned long long a, unsigned long long b) {
  std::fprintf(stderr, "trace analysis contract broken: %s (%llu vs %llu)\n", what, a, b);
  std::abort();
}

d::CandumpLog parse(std::string_view text) {
  d::ReadOptions opts;
  opts.skip_bad = true;
  switch (d::detect_trace_format("fuzz", text.substr(0, 64))) {
    case d::TraceFormat::kAsc:
      return d::parse_asc(text, "fuzz", opts);
    case d::TraceFormat::kTrc:
      return d::parse_trc(text, "fuzz", opts);
    case d::TraceFormat::kBlf:  // binary: fuzzed by ilcan_trace_text_fuzz; read here as text
    case d::TraceFormat::kCandump:
      break;
  }
  return d::parse_candump(text, "fuzz", opts);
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

  // The reader's steps back against a recount.
  const d::TimeSteps& steps = log.time_steps;
  std::uint64_t back = 0;
  std::int64_t prev = std::numeric_limits<std::int64_t>::min();
  for (const d::LogEntry& e : log.entries) {
    if (e.kind != d::LogEntry::Kind::kFrame) continue;
    const std::int64_t t = e.t_ns();
    if (t < 0) broken("a negative timestamp", 0, 0);
    if (t < prev && back++ == 0 && (t != steps.first_ns || prev != steps.previous_ns))
      broken("the first step back differs from the recount", 0, 0);
    prev = t;
  }
  if (back != steps.back) broken("steps back: reader vs recount", steps.back, back);
  if ((steps.back == 0) != (steps.first_line == 0))
    broken("a step back without its line (or a line without one)", steps.back, steps.first_line);
  if (steps.back > 0 && !(steps.first_ns < steps.previous_ns))
    broken("the first step back does not go back", 0, 0);

  // trace stats.
  d::TraceStatsBuilder stats;
  stats.add(log);
  const d::TraceStats s = stats.finish();
  if (s.non_monotonic != steps.back)
    broken("steps back: trace stats vs reader", s.non_monotonic, steps.back);
  if (!std::isfinite(s.duration_s)) broken("duration not finite", 0, 0);

  // trace report's bus-load windows.
  constexpr std::int64_t kWindowNs = 100'000'000;
  std::vector<d::LoadWindows> windows(4, d::LoadWindows(kWindowNs));
  std::vector<std::uint64_t> frames(4, 0), in(4, 0);
  const d::BusTiming timing{1'000'000, 2'000'000};
  for (const d::LogEntry& e : log.entries) {
    if (e.kind != d::LogEntry::Kind::kFrame) continue;
    const std::size_t b = e.iface % 4U;
    ++frames[b];
    if (windows[b].add(e.t_ns(), d::exact_wire_time_ns(e.frame, timing))) ++in[b];
  }
  for (std::size_t b = 0; b < windows.size(); ++b) {
    if (in[b] + windows[b].outside() != frames[b])
      broken("frames neither in a window nor outside", in[b] + windows[b].outside(), frames[b]);
    const std::vector<double> load = windows[b].finish(10'000'000);
    if (load.size() > d::LoadWindows::kMaxWindows)
      broken("more windows than kMaxWindows", load.size(), d::LoadWindows::kMaxWindows);
    for (const double v : load)
      if (!std::isfinite(v) || v < 0) broken("a load not finite or negative", 0, 0);
  }
  return 0;
}
