// The warning of the trace commands on a trace whose timestamps go back (the readers note
// every such frame line in drivers::CandumpLog::time_steps): where the first one is, how far
// it goes back, how many there are. Printed by stats and report (with their results, which
// then mix time orders) and by decode (on standard error: its rows keep the file's order).
#pragma once

#include <string>

#include "ilcan/drivers/candump_log.hpp"

namespace ilcan::app {

//! "warning: FILE:LINE: timestamp T goes back D s from the previous frame line's P; N line(s)
//! go back in time" (T, P and D exact, seconds to the nanosecond), then `consequence` if not
//! empty (": intervals below are not reliable"); "" when no timestamp goes back.
[[nodiscard]] std::string time_steps_warning(const std::string& file,
                                             const drivers::TimeSteps& steps,
                                             const std::string& consequence = "");

}  // namespace ilcan::app
