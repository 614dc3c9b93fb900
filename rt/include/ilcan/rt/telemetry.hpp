// Cycle telemetry of the fixed-step loop (Real-time controller issue): per cycle the period,
// the execution time and the wake-up latency; running min/mean/max, a fixed-bin histogram and
// the overrun count. record() is noexcept and allocation-free; the object is a few fixed
// arrays (trivially copyable, so a snapshot is a memcpy), and format_report() (configure /
// non-real-time side) turns it into text.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <string>

namespace ilcan::rt {

//! Min/mean/max and a histogram of one quantity [ns]: kBins bins of bin_ns from origin_ns,
//! plus an underflow and an overflow bin.
class Distribution {
 public:
  static constexpr std::size_t kBins = 1000;  //!< regular bins

  //! @param origin_ns  lower edge of the first bin [ns]
  //! @param bin_ns     bin width [ns], > 0 (a non-positive width is taken as 1 ns)
  explicit Distribution(std::int64_t origin_ns = 0, std::int64_t bin_ns = 1000) noexcept
      : origin_(origin_ns), bin_(bin_ns > 0 ? bin_ns : 1) {}

  void add(std::int64_t v_ns) noexcept {
    if (count_ == 0 || v_ns < min_) min_ = v_ns;
    if (count_ == 0 || v_ns > max_) max_ = v_ns;
    ++count_;
    sum_ += v_ns;
    if (v_ns < origin_) {
      ++under_;
    } else {
      const std::int64_t b = (v_ns - origin_) / bin_;
      if (b >= static_cast<std::int64_t>(kBins)) {
        ++over_;
      } else {
        ++bins_[static_cast<std::size_t>(b)];
      }
    }
  }
  void clear() noexcept { *this = Distribution(origin_, bin_); }

  [[nodiscard]] std::uint64_t count() const noexcept { return count_; }
  [[nodiscard]] std::int64_t min_ns() const noexcept { return min_; }  //!< 0 when empty
  [[nodiscard]] std::int64_t max_ns() const noexcept { return max_; }  //!< 0 when empty
  //! Arithmetic mean [ns]; 0 when empty.
  [[nodiscard]] double mean_ns() const noexcept {
    return count_ == 0 ? 0.0 : static_cast<double>(sum_) / static_cast<double>(count_);
  }
  [[nodiscard]] std::int64_t origin_ns() const noexcept { return origin_; }
  [[nodiscard]] std::int64_t bin_ns() const noexcept { return bin_; }
  //! Count in regular bin b, [origin + b·bin, origin + (b+1)·bin).
  [[nodiscard]] std::uint64_t bin(std::size_t b) const noexcept { return b < kBins ? bins_[b] : 0; }
  [[nodiscard]] std::uint64_t underflow() const noexcept { return under_; }  //!< below origin
  [[nodiscard]] std::uint64_t overflow() const noexcept { return over_; }    //!< beyond the bins
  //! An upper bound of the q-quantile (0 ≤ q ≤ 1) from the histogram [ns]: the upper edge of
  //! the bin that holds it, min_ns() for underflow, max_ns() for overflow; 0 when empty.
  [[nodiscard]] std::int64_t quantile_ns(double q) const noexcept;

 private:
  std::int64_t origin_;
  std::int64_t bin_;
  std::uint64_t count_ = 0;
  std::int64_t sum_ = 0;  //!< [ns]; 2^63 ns is 292 years of samples
  std::int64_t min_ = 0;
  std::int64_t max_ = 0;
  std::uint64_t under_ = 0;
  std::uint64_t over_ = 0;
  std::array<std::uint64_t, kBins> bins_{};
};

//! One cycle's timing.
struct CycleTiming {
  std::int64_t period_ns = -1;  //!< wake − previous wake [ns]; < 0: none (the first cycle)
  std::int64_t exec_ns = 0;     //!< wake → work done [ns]
  std::int64_t latency_ns = 0;  //!< deadline → wake [ns]
  std::uint32_t skipped = 0;    //!< grid points dropped (PeriodicTimer, OverrunPolicy::kSkip)
};

//! The loop's telemetry. Histograms: period 1 µs bins over nominal ± 500 µs (of a 1 ms period;
//! ± half the period in general), execution time and latency 1 µs bins over [0, 1 ms).
//!
//! A cycle overruns when its work ends after the next deadline (latency + exec > period) or
//! when grid points were skipped; overruns are counted, and so are the consecutive ones the
//! supervisor's "N consecutive overruns" rule needs.
class CycleTelemetry {
 public:
  //! @param nominal_period_ns  the control period [ns], > 0
  explicit CycleTelemetry(std::int64_t nominal_period_ns = 1'000'000) noexcept;

  //! Adds one cycle. Returns true when it overran.
  bool record(const CycleTiming& c) noexcept;

  void clear() noexcept;

  [[nodiscard]] std::int64_t nominal_period_ns() const noexcept { return period_; }
  [[nodiscard]] std::uint64_t cycles() const noexcept { return cycles_; }
  [[nodiscard]] const Distribution& period() const noexcept { return period_dist_; }
  [[nodiscard]] const Distribution& exec() const noexcept { return exec_dist_; }
  [[nodiscard]] const Distribution& latency() const noexcept { return latency_dist_; }
  [[nodiscard]] std::uint64_t overruns() const noexcept { return overruns_; }
  [[nodiscard]] std::uint64_t consecutive_overruns() const noexcept { return consecutive_; }
  [[nodiscard]] std::uint64_t max_consecutive_overruns() const noexcept { return max_consecutive_; }
  [[nodiscard]] std::uint64_t skipped() const noexcept { return skipped_; }  //!< grid points

 private:
  std::int64_t period_;
  std::uint64_t cycles_ = 0;
  std::uint64_t overruns_ = 0;
  std::uint64_t consecutive_ = 0;
  std::uint64_t max_consecutive_ = 0;
  std::uint64_t skipped_ = 0;
  Distribution period_dist_;
  Distribution exec_dist_;
  Distribution latency_dist_;
};

//! A text summary (non-real-time: allocates): cycles, overruns, a min/mean/p50/p99/p99.9/max
//! table in µs, and each histogram's non-empty bins.
[[nodiscard]] std::string format_report(const CycleTelemetry& t, bool with_histograms = true);

}  // namespace ilcan::rt
