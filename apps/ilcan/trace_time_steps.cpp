#include "trace_time_steps.hpp"

#include <cinttypes>
#include <cstdio>

namespace ilcan::app {
namespace {

// Seconds to the nanosecond of t >= 0 [ns] ("1699999999.850000000").
std::string seconds(std::int64_t t) {
  char b[32];
  std::snprintf(b, sizeof b, "%" PRId64 ".%09" PRId64, t / 1'000'000'000, t % 1'000'000'000);
  return b;
}

}  // namespace

std::string time_steps_warning(const std::string& file, const drivers::TimeSteps& steps,
                               const std::string& consequence) {
  if (steps.back == 0) return {};
  // Both stamps are in [0, INT64_MAX] (LogEntry::t_ns), so the difference cannot overflow.
  return "warning: " + file + ":" + std::to_string(steps.first_line) + ": timestamp " +
         seconds(steps.first_ns) + " goes back " + seconds(steps.previous_ns - steps.first_ns) +
         " s from the previous frame line's " + seconds(steps.previous_ns) + "; " +
         std::to_string(steps.back) + " line(s) go back in time" + consequence + "\n";
}

}  // namespace ilcan::app
