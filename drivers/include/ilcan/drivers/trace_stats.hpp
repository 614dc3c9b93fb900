// Statistics of a captured trace (candump log): frames per interface and id, rates,
// duration, gaps, estimated bus load, error frames and drops. Offline code.
#pragma once

#include <cstddef>
#include <array>
#include <cstdint>
#include <unordered_map>
#include <string>
#include <vector>

#include "ilcan/drivers/bus_load.hpp"
#include "ilcan/drivers/candump_log.hpp"

namespace ilcan::drivers {

//! One identifier on one interface.
struct IdStats {
  std::uint16_t iface = 0;       //!< interface index into CandumpLog::interfaces
  std::uint32_t id = 0;          //!< identifier
  bool extended = false;         //!< 29-bit id
  bool fd = false;               //!< seen as CAN FD
  std::uint64_t count = 0;       //!< frames
  double first_s = 0;            //!< first timestamp [s] since the trace start
  double last_s = 0;             //!< last timestamp [s] since the trace start
  double median_period_s = 0;    //!< median interval between frames [s]
  double max_interval_s = 0;     //!< longest interval between frames [s]
  std::uint64_t gaps = 0;        //!< intervals longer than gap_factor × median
  double first_gap_s = -1;       //!< time of the first gap [s] since start, -1 if none
};

//! One interface.
struct IfaceStats {
  std::string name;                //!< interface name
  std::uint64_t frames = 0;        //!< data and remote frames
  std::uint64_t fd_frames = 0;     //!< of which CAN FD
  std::uint64_t error_frames = 0;  //!< error frames
  std::uint64_t bus_off = 0;       //!< error frames reporting bus-off
  std::uint64_t error_passive = 0; //!< error frames reporting error-passive
  std::uint64_t dropped = 0;       //!< frames reported dropped by DROPCOUNT lines
  double busy_s = 0;               //!< worst-case wire time of all frames [s]
  double load = 0;                 //!< busy_s / trace duration
  std::uint32_t max_tx_errors = 0; //!< largest TX error counter seen in error frames
  std::uint32_t max_rx_errors = 0; //!< largest RX error counter seen in error frames
};

//! Whole-trace statistics.
struct TraceStats {
  std::uint64_t frames = 0;            //!< all frame lines
  std::uint64_t drop_lines = 0;        //!< DROPCOUNT lines
  double start_s = 0;                  //!< first timestamp [s since epoch]
  double duration_s = 0;               //!< last − first timestamp [s]
  std::uint64_t non_monotonic = 0;     //!< lines whose timestamp goes backwards
  std::vector<IfaceStats> interfaces;  //!< per interface, in log order
  std::vector<IdStats> ids;            //!< per (interface, id), sorted by interface then id
};

//! Options of the statistics.
struct TraceStatsOptions {
  BusTiming timing{1'000'000, 0};  //!< assumed bit rates of every interface
  double gap_factor = 1.5;         //!< interval > gap_factor × median counts as a gap
  std::size_t min_frames_for_gaps = 10;  //!< ids with fewer frames are not gap-checked
};

//! The statistics of a whole log in memory (one TraceStatsBuilder::add).
[[nodiscard]] TraceStats compute_trace_stats(const CandumpLog& log,
                                             const TraceStatsOptions& options = {});

//! Exact distribution of integer values (intervals, latencies) in memory per distinct value,
//! not per value: an open-addressing table of (value, count, first occurrence). A candump
//! log's microsecond stamps give a few hundred distinct intervals per id, so a streamed 2 GB
//! log keeps medians, maxima and gaps exact in a few MB.
class ValueHistogram {
 public:
  struct Bin {
    std::int64_t value = 0;
    std::uint64_t count = 0;    //!< 0: an empty slot
    std::uint64_t first = 0;    //!< index of its first occurrence among the values added
    std::int64_t first_at = 0;  //!< the `at` given with that occurrence
  };
  void add(std::int64_t value, std::int64_t at = 0);
  [[nodiscard]] std::uint64_t count() const noexcept { return count_; }
  [[nodiscard]] bool empty() const noexcept { return count_ == 0; }
  //! The distinct values, ascending.
  [[nodiscard]] std::vector<Bin> sorted() const;

 private:
  std::uint64_t count_ = 0;
  std::size_t used_ = 0;
  std::vector<Bin> bins_;  // size 0 or a power of two, at most half full
};

//! The element at index k (0-based) of the sorted values of a sorted() histogram.
[[nodiscard]] std::int64_t nth_value(const std::vector<ValueHistogram::Bin>& sorted,
                                     std::uint64_t k) noexcept;

//! The same statistics over a streamed log (stream_trace_file): add() every batch in order,
//! then finish(). Memory: per (interface, id) a histogram of its distinct intervals (exact
//! median, maximum, gaps), not the entries.
class TraceStatsBuilder {
 public:
  explicit TraceStatsBuilder(const TraceStatsOptions& options = {});
  //! One batch: log.entries the batch, log.interfaces every name so far.
  void add(const CandumpLog& log);
  //! The statistics of everything added; the builder starts over.
  [[nodiscard]] TraceStats finish();

 private:
  struct Track {
    IdStats stats;
    std::int64_t first_ns = 0;
    std::int64_t last_ns = 0;
    ValueHistogram intervals;  // [ns]
  };
  std::int64_t wire_ns(const CanFrame& f) noexcept;
  Track& track(std::uint16_t iface, const CanFrame& f);

  TraceStatsOptions options_;
  TraceStats stats_;
  bool first_ = true;
  std::int64_t t0_ = 0, prev_ = 0, last_ = 0;
  std::vector<Track> tracks_;
  std::vector<std::vector<std::uint32_t>> standard_;      // per interface: 11-bit id → track + 1
  std::unordered_map<std::uint64_t, std::uint32_t> other_;  // 29-bit ids, bad ids → track + 1
  std::array<std::int64_t, 16 * 256> wire_ns_{};          // worst-case wire time per frame kind
};

}  // namespace ilcan::drivers
