#include "ilcan/drivers/trace_stats.hpp"

#include <algorithm>
#include <tuple>

#include "ilcan/drivers/error_frame.hpp"

namespace ilcan::drivers {

TraceStatsBuilder::TraceStatsBuilder(const TraceStatsOptions& options) : options_(options) {
  wire_ns_.fill(-1);
}

std::int64_t TraceStatsBuilder::wire_ns(const CanFrame& f) noexcept {
  // worst_case_bits depends on the flags, the length and BRS only: one table entry per kind.
  if (f.error()) [[unlikely]]
    return wire_time_ns(f, options_.timing);
  const std::size_t key = (static_cast<std::size_t>(f.flags & 0x0FU) << 8U) |
                          (static_cast<std::size_t>(f.fd_flags & kBrs) << 7U) |
                          std::min<std::size_t>(f.len, 64);
  std::int64_t& w = wire_ns_[key];
  if (w < 0) [[unlikely]]
    w = wire_time_ns(f, options_.timing);
  return w;
}

TraceStatsBuilder::Track& TraceStatsBuilder::track(std::uint16_t iface, const CanFrame& f) {
  std::uint32_t* slot = nullptr;
  if (!f.extended() && f.id < 2048) [[likely]] {
    if (standard_.size() <= iface) standard_.resize(std::size_t{iface} + 1);
    auto& table = standard_[iface];
    if (table.empty()) table.assign(2048, 0);
    slot = &table[f.id];
  } else {
    const std::uint64_t key = (std::uint64_t{iface} << 33U) | (std::uint64_t{f.id} << 1U) |
                              (f.extended() ? 1U : 0U);
    slot = &other_[key];
  }
  if (*slot == 0) {
    tracks_.emplace_back();
    *slot = static_cast<std::uint32_t>(tracks_.size());
  }
  return tracks_[*slot - 1];
}

void TraceStatsBuilder::add(const CandumpLog& log) {
  TraceStats& s = stats_;
  for (std::size_t i = s.interfaces.size(); i < log.interfaces.size(); ++i)
    s.interfaces.emplace_back().name = log.interfaces[i];
  for (const LogEntry& e : log.entries) {
    const std::int64_t t = e.t_ns();
    if (first_) {
      t0_ = prev_ = last_ = t;
      first_ = false;
    }
    if (t < prev_) ++s.non_monotonic;
    prev_ = t;
    last_ = std::max(last_, t);
    if (e.iface >= s.interfaces.size()) continue;  // malformed log object: ignore the entry
    IfaceStats& is = s.interfaces[e.iface];
    if (e.kind == LogEntry::Kind::kDropCount) {
      ++s.drop_lines;
      is.dropped += e.dropped;
      continue;
    }
    ++s.frames;
    is.busy_s += static_cast<double>(wire_ns(e.frame)) * 1e-9;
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
    Track& tr = track(e.iface, e.frame);
    if (tr.stats.count == 0) {
      tr.stats.iface = e.iface;
      tr.stats.id = e.frame.id;
      tr.stats.extended = e.frame.extended();
      tr.first_ns = t;
    } else {
      tr.intervals.push_back(t - tr.last_ns);
    }
    tr.stats.fd = tr.stats.fd || e.frame.fd();
    tr.last_ns = t;
    ++tr.stats.count;
  }
}

TraceStats TraceStatsBuilder::finish() {
  TraceStats s = std::move(stats_);
  stats_ = {};
  s.start_s = static_cast<double>(t0_) * 1e-9;
  s.duration_s = static_cast<double>(last_ - t0_) * 1e-9;
  for (IfaceStats& is : s.interfaces) is.load = s.duration_s > 0 ? is.busy_s / s.duration_s : 0;

  // Per (interface, id, extended), in that order.
  std::vector<std::size_t> order(tracks_.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  const auto key = [&](std::size_t i) {
    const IdStats& st = tracks_[i].stats;
    return std::make_tuple(st.iface, st.id, st.extended);
  };
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return key(a) < key(b); });
  const auto sec = [](std::int64_t ns) { return static_cast<double>(ns) * 1e-9; };
  for (const std::size_t i : order) {
    Track& tr = tracks_[i];
    IdStats st = tr.stats;
    st.first_s = sec(tr.first_ns - t0_);
    st.last_s = sec(tr.last_ns - t0_);
    if (!tr.intervals.empty()) {
      std::vector<std::int64_t> sorted = tr.intervals;
      std::nth_element(sorted.begin(),
                       sorted.begin() + static_cast<std::ptrdiff_t>(sorted.size() / 2),
                       sorted.end());
      st.median_period_s = sec(sorted[sorted.size() / 2]);
      st.max_interval_s = sec(*std::max_element(tr.intervals.begin(), tr.intervals.end()));
      if (st.count >= options_.min_frames_for_gaps && st.median_period_s > 0) {
        std::int64_t at = tr.first_ns;  // start of interval k
        for (const std::int64_t d : tr.intervals) {
          if (sec(d) > options_.gap_factor * st.median_period_s) {
            if (st.gaps == 0) st.first_gap_s = sec(at - t0_);
            ++st.gaps;
          }
          at += d;
        }
      }
    }
    s.ids.push_back(st);
  }
  tracks_.clear();
  standard_.clear();
  other_.clear();
  first_ = true;
  return s;
}

TraceStats compute_trace_stats(const CandumpLog& log, const TraceStatsOptions& options) {
  TraceStatsBuilder b(options);
  b.add(log);
  return b.finish();
}

}  // namespace ilcan::drivers
