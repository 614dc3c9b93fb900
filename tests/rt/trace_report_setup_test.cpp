// The trace report's setup of the default configuration: its buses with the trace's
// interfaces, the six drives and the IMU at their bus and node id, the master, the period; and
// the builder it makes classifies by the configuration's frame directory.
#include "ilcan/rt/trace_report_setup.hpp"

#include <gtest/gtest.h>

#include <stdexcept>
#include <string>
#include <vector>

#include "ilcan/config/robot_config.hpp"
#include "ilcan/drivers/candump_log.hpp"

using namespace ilcan;

namespace {

config::RobotConfig default_config() {
  return config::load_robot_config(std::string(ILCAN_SOURCE_DIR) + "/config/default.yaml");
}

TEST(TraceReportSetup, OfTheDefaultConfiguration) {
  const auto cfg = default_config();
  const std::vector<std::string> ifaces = {"vcan0", "vcan1", "vcan2"};
  const drivers::TraceReportSetup s = rt::make_trace_report_setup(cfg, ifaces);
  ASSERT_EQ(s.buses.size(), 3U);
  EXPECT_EQ(s.buses[1].name, "can1");
  EXPECT_EQ(s.buses[1].interface, "vcan1");
  EXPECT_EQ(s.buses[1].timing.bitrate, 1'000'000U);
  ASSERT_EQ(s.drives.size(), 6U);
  EXPECT_EQ(s.drives[3].name, "j4");
  EXPECT_EQ(s.drives[3].bus, 1U);
  EXPECT_EQ(s.drives[3].node, 4U);
  ASSERT_TRUE(s.imu.has_value());
  EXPECT_EQ(s.imu->name, "imu");
  EXPECT_EQ(s.imu->bus, 2U);
  EXPECT_EQ(s.imu->node, 20U);
  EXPECT_EQ(s.master_node, cfg.master.node);
  EXPECT_EQ(s.master_heartbeat_ms, cfg.master.heartbeat_ms);
  EXPECT_EQ(s.sync_period_us, 1000U);
  EXPECT_FALSE(s.keep_series);
  EXPECT_THROW((void)rt::make_trace_report_setup(cfg, std::vector<std::string>{"can0"}),
               std::invalid_argument);
}

TEST(TraceReportSetup, TheBuilderUsesTheConfigurationsDirectory) {
  const auto cfg = default_config();
  const std::vector<std::string> ifaces = {"can0", "can1", "can2"};
  drivers::TraceReportBuilder b = rt::make_trace_report_builder(cfg, ifaces, true);
  // j4's TPDO1 (node 4) on can1 100 us after a SYNC; the IMU's heartbeat (node 20) on can2.
  b.add(
      drivers::parse_candump("(1.000000) can1 080#\n(1.000100) can1 184#3702000000000000\n"
                             "(1.000200) can2 714#05\n",
                             "t.log"));
  const drivers::TraceReport r = b.finish();
  EXPECT_EQ(r.nodes[3].latency.values, (std::vector<std::int64_t>{100'000}));
  EXPECT_EQ(r.nodes[6].name, "imu");
  EXPECT_EQ(r.nodes[6].beats, 1U);
  EXPECT_EQ(r.unmapped, 0U);
}

}  // namespace
