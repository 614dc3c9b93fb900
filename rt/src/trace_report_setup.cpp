#include "ilcan/rt/trace_report_setup.hpp"

#include <stdexcept>

#include "ilcan/rt/frame_directory.hpp"

namespace ilcan::rt {

drivers::TraceReportSetup make_trace_report_setup(const config::RobotConfig& cfg,
                                                  std::span<const std::string> interfaces) {
  if (interfaces.size() != cfg.buses.size())
    throw std::invalid_argument("trace report: " + std::to_string(interfaces.size()) +
                                " trace interface(s) for " + std::to_string(cfg.buses.size()) +
                                " configured bus(es)");
  drivers::TraceReportSetup s;
  for (std::size_t b = 0; b < cfg.buses.size(); ++b)
    s.buses.push_back(
        {cfg.buses[b].name, interfaces[b], {cfg.buses[b].bitrate, cfg.buses[b].fd_data_bitrate}});
  for (const auto& j : cfg.joints) s.drives.push_back({j.name, cfg.bus_index(j.bus), j.node});
  if (cfg.imu)
    s.imu = drivers::TraceReportDevice{"imu", cfg.bus_index(cfg.imu->bus), cfg.imu->node};
  s.master_node = cfg.master.node;
  s.master_heartbeat_ms = cfg.master.heartbeat_ms;
  s.sync_period_us = cfg.control_period_us;
  return s;
}

drivers::TraceReportBuilder make_trace_report_builder(const config::RobotConfig& cfg,
                                                      std::span<const std::string> interfaces,
                                                      bool keep_series) {
  drivers::TraceReportSetup s = make_trace_report_setup(cfg, interfaces);
  s.keep_series = keep_series;
  return {std::move(s), make_frame_directory(cfg)};
}

}  // namespace ilcan::rt
