// Bus load per fixed time window of a trace (trace report's 100 ms windows): the wire time of
// each frame added to the window of its timestamp, windows counted from the first frame's.
// Memory is bounded whatever the timestamps: a frame before the first one (time stepping
// back) or kMaxWindows windows or more after it (a clock jump of days or years, stamps past
// 2262 saturated) is not in any window and only counted (outside()), instead of a window
// index of -1 or an array sized from the time span. Offline code.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace ilcan::drivers {

class LoadWindows {
 public:
  //! Windows kept at most: 2^22 (116.5 h of 100 ms windows, 32 MiB).
  static constexpr std::size_t kMaxWindows = std::size_t{1} << 22U;

  //! window_ns > 0.
  explicit LoadWindows(std::int64_t window_ns) noexcept : window_ns_(window_ns) {}

  //! A frame at t_ns [ns] (>= 0) that keeps the bus busy for busy_ns [ns]. Returns false (and
  //! counts it in outside()) when it is in no window.
  bool add(std::int64_t t_ns, std::int64_t busy_ns);

  //! The load of each window (busy time / window), from the first frame's window to the last
  //! frame's; the last window, partial, over its own span up to the last frame, dropped when
  //! that span is under min_last_ns. Empty when no frame was added.
  [[nodiscard]] std::vector<double> finish(std::int64_t min_last_ns) const;

  //! The first frame's time [ns]: window i starts at start_ns() + i * window_ns(); -1: none.
  [[nodiscard]] std::int64_t start_ns() const noexcept { return start_; }
  [[nodiscard]] std::int64_t window_ns() const noexcept { return window_ns_; }
  //! Frames in no window: before the first frame, or kMaxWindows windows or more after it.
  [[nodiscard]] std::uint64_t outside() const noexcept { return outside_; }
  //! Of which before the first frame.
  [[nodiscard]] std::uint64_t before() const noexcept { return before_; }

 private:
  std::int64_t window_ns_;
  std::int64_t start_ = -1;
  std::int64_t last_ = -1;  // the last frame in a window [ns]
  std::uint64_t outside_ = 0;
  std::uint64_t before_ = 0;
  std::vector<double> load_;
};

}  // namespace ilcan::drivers
