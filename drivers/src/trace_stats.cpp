#include "ilcan/drivers/trace_stats.hpp"

#include <algorithm>
#include <map>
#include <tuple>

#include "ilcan/drivers/error_frame.hpp"

namespace ilcan::drivers {

TraceStats compute_trace_stats(const CandumpLog& log, const TraceStatsOptions& options) {
  TraceStats s;
  s.interfaces.resize(log.interfaces.size());
  for (std::size_t i = 0; i < log.interfaces.size(); ++i) s.interfaces[i].name = log.interfaces[i];

  struct Track {
    IdStats stats;
    std::int64_t last_ns = 0;
    std::vector<double> intervals;  // [s]
    std::vector<double> at;         // start time of each interval [s since trace start]
  };
  std::map<std::tuple<std::uint16_t, std::uint32_t, bool>, Track> tracks;

  bool first = true;
  std::int64_t t0 = 0;
  std::int64_t prev = 0;
  std::int64_t last = 0;
  for (const LogEntry& e : log.entries) {
    const std::int64_t t = e.t_ns();
    if (first) {
      t0 = prev = last = t;
      first = false;
    }
    if (t < prev) ++s.non_monotonic;
    prev = t;
    last = std::max(last, t);
    if (e.iface >= s.interfaces.size()) continue;  // malformed log object: ignore the entry
    IfaceStats& is = s.interfaces[e.iface];
    if (e.kind == LogEntry::Kind::kDropCount) {
      ++s.drop_lines;
      is.dropped += e.dropped;
      continue;
    }
    ++s.frames;
    is.busy_s += static_cast<double>(wire_time_ns(e.frame, options.timing)) * 1e-9;
    if (e.frame.error()) {
      ++is.error_frames;
      const ErrorFrameInfo info = decode_error_frame(e.frame);
      if (info.condition == BusCondition::kBusOff) ++is.bus_off;
      if (info.condition == BusCondition::kErrorPassive) ++is.error_passive;
      is.max_tx_errors = std::max<std::uint32_t>(is.max_tx_errors, info.tx_errors);
      is.max_rx_errors = std::max<std::uint32_t>(is.max_rx_errors, info.rx_errors);
      continue;
    }
    ++is.frames;
    if (e.frame.fd()) ++is.fd_frames;
    Track& tr = tracks[{e.iface, e.frame.id, e.frame.extended()}];
    const double rel = static_cast<double>(t - t0) * 1e-9;
    if (tr.stats.count == 0) {
      tr.stats.iface = e.iface;
      tr.stats.id = e.frame.id;
      tr.stats.extended = e.frame.extended();
      tr.stats.first_s = rel;
    } else {
      tr.intervals.push_back(static_cast<double>(t - tr.last_ns) * 1e-9);
      tr.at.push_back(static_cast<double>(tr.last_ns - t0) * 1e-9);
    }
    tr.stats.fd = tr.stats.fd || e.frame.fd();
    tr.stats.last_s = rel;
    tr.last_ns = t;
    ++tr.stats.count;
  }
  s.start_s = static_cast<double>(t0) * 1e-9;
  s.duration_s = static_cast<double>(last - t0) * 1e-9;
  for (IfaceStats& is : s.interfaces) is.load = s.duration_s > 0 ? is.busy_s / s.duration_s : 0;

  for (auto& [key, tr] : tracks) {
    IdStats st = tr.stats;
    if (!tr.intervals.empty()) {
      std::vector<double> sorted = tr.intervals;
      std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(sorted.size() / 2),
                       sorted.end());
      st.median_period_s = sorted[sorted.size() / 2];
      st.max_interval_s = *std::max_element(tr.intervals.begin(), tr.intervals.end());
      if (st.count >= options.min_frames_for_gaps && st.median_period_s > 0) {
        for (std::size_t i = 0; i < tr.intervals.size(); ++i) {
          if (tr.intervals[i] > options.gap_factor * st.median_period_s) {
            if (st.gaps == 0) st.first_gap_s = tr.at[i];
            ++st.gaps;
          }
        }
      }
    }
    s.ids.push_back(st);
  }
  return s;
}

}  // namespace ilcan::drivers
