// What drivers::TraceReportBuilder (`ilcan trace report`) is given of a robot configuration:
// its buses with their trace interfaces and bit rates, every joint's drive and the IMU at
// their bus and node id, the master's node id and heartbeat period, the SYNC period — beside
// the same configuration's frame directory (make_frame_directory). Configure-time code.
#pragma once

#include <span>
#include <string>

#include "ilcan/config/robot_config.hpp"
#include "ilcan/drivers/trace_report.hpp"

namespace ilcan::rt {

//! The report setup of cfg; interfaces[b]: the trace's interface name of bus b.
//! @throws std::invalid_argument when interfaces does not name one per configured bus.
[[nodiscard]] drivers::TraceReportSetup make_trace_report_setup(
    const config::RobotConfig& cfg, std::span<const std::string> interfaces);

//! The builder of cfg's report (its setup and make_frame_directory(cfg)).
[[nodiscard]] drivers::TraceReportBuilder make_trace_report_builder(
    const config::RobotConfig& cfg, std::span<const std::string> interfaces,
    bool keep_series = false);

}  // namespace ilcan::rt
