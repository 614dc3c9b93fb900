#include "ilcan/drivers/load_windows.hpp"

#include <algorithm>

namespace ilcan::drivers {

bool LoadWindows::add(std::int64_t t, std::int64_t busy_ns) {
  if (start_ < 0) start_ = t;
  // t and start_ are both >= 0: the difference cannot overflow.
  if (t < start_) {
    ++outside_;
    ++before_;
    return false;
  }
  const std::int64_t w = (t - start_) / window_ns_;
  if (w >= static_cast<std::int64_t>(kMaxWindows)) {
    ++outside_;
    return false;
  }
  const auto i = static_cast<std::size_t>(w);
  if (load_.size() <= i) load_.resize(i + 1, 0.0);
  load_[i] += static_cast<double>(busy_ns) / static_cast<double>(window_ns_);
  last_ = std::max(last_, t);
  return true;
}

std::vector<double> LoadWindows::finish(std::int64_t min_last_ns) const {
  std::vector<double> v = load_;
  if (v.empty()) return v;
  const std::int64_t span = last_ - start_ - static_cast<std::int64_t>(v.size() - 1) * window_ns_;
  if (span <= 0 || span < min_last_ns) {
    v.pop_back();
  } else {
    v.back() *= static_cast<double>(window_ns_) / static_cast<double>(span);
  }
  return v;
}

}  // namespace ilcan::drivers
