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

namespace {

// Hash of an interval: its high product bits folded down (intervals in whole microseconds
// are multiples of 8 ns: their low bits alone would cluster).
std::size_t slot_of(std::int64_t interval) noexcept {
  std::uint64_t h = static_cast<std::uint64_t>(interval) * 0x9E3779B97F4A7C15ULL;
  h ^= h >> 32U;
  return static_cast<std::size_t>(h);
}

}  // namespace

void ValueHistogram::add(std::int64_t value, std::int64_t at) {
  if (2 * (used_ + 1) > bins_.size()) {  // grow: at most half full
    std::vector<Bin> old = std::move(bins_);
    bins_.assign(std::max<std::size_t>(16, 2 * old.size()), Bin{});
    for (const Bin& b : old)
      if (b.count != 0) {
        std::size_t i = slot_of(b.value) & (bins_.size() - 1);
        while (bins_[i].count != 0) i = (i + 1) & (bins_.size() - 1);
        bins_[i] = b;
      }
  }
  const std::size_t mask = bins_.size() - 1;
  std::size_t i = slot_of(value) & mask;
  for (;;) {
    Bin& b = bins_[i];
    if (b.count == 0) {
      b = {value, 1, count_, at};
      ++used_;
      break;
    }
    if (b.value == value) {
      ++b.count;
      break;
    }
    i = (i + 1) & mask;
  }
  ++count_;
}

std::vector<ValueHistogram::Bin> ValueHistogram::sorted() const {
  std::vector<Bin> v;
  v.reserve(used_);
  for (const Bin& b : bins_)
    if (b.count != 0) v.push_back(b);
  std::sort(v.begin(), v.end(), [](const Bin& a, const Bin& b) { return a.value < b.value; });
  return v;
}

std::int64_t nth_value(const std::vector<ValueHistogram::Bin>& sorted, std::uint64_t k) noexcept {
  std::uint64_t below = 0;
  for (const auto& b : sorted) {
    if (below + b.count > k) return b.value;
    below += b.count;
  }
  return sorted.empty() ? 0 : sorted.back().value;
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
      tr.intervals.add(t - tr.last_ns, tr.last_ns);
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
      const std::uint64_t n = tr.intervals.count();
      const std::vector<ValueHistogram::Bin> bins = tr.intervals.sorted();
      tr.intervals = {};
      st.median_period_s = sec(nth_value(bins, n / 2));
      st.max_interval_s = sec(bins.back().value);
      if (st.count >= options_.min_frames_for_gaps && st.median_period_s > 0) {
        std::uint64_t first = ~std::uint64_t{0};
        for (const auto& b : bins) {
          if (sec(b.value) > options_.gap_factor * st.median_period_s) {
            st.gaps += b.count;
            if (b.first < first) {  // the first gap in the order of the log
              first = b.first;
              st.first_gap_s = sec(b.first_at - t0_);
            }
          }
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
