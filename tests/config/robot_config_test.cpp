// The robot configuration loader: shipped files load; every bad input is reported with
// file:line, key and what was expected; unknown keys and duplicates are errors.
#include <gtest/gtest.h>

#include <string>

#include "ilcan/config/robot_config.hpp"

using ilcan::config::ConfigError;
using ilcan::config::load_robot_config;
using ilcan::config::parse_robot_config;

namespace {

const char* kGood = R"(robot: r
control_period_us: 1000
buses:
  - {name: can0, bitrate: 1000000}
  - name: can1
    interface: vcan7
    bitrate: 500000
    load_limit: 0.5
joints:
  - {name: j1, bus: can0, node: 1}
  - {name: j2, bus: can1, node: 1}
imu: {bus: can1, node: 20}
)";

// Parses text expected to fail; returns the message.
std::string error_of(const std::string& yaml) {
  try {
    (void)parse_robot_config(yaml, "robot.yaml");
  } catch (const ConfigError& e) {
    return e.what();
  }
  ADD_FAILURE() << "expected a ConfigError for:\n" << yaml;
  return {};
}

TEST(RobotConfig, ParsesAValidFile) {
  const auto cfg = parse_robot_config(kGood, "robot.yaml");
  EXPECT_EQ(cfg.robot, "r");
  EXPECT_EQ(cfg.control_period_us, 1000U);
  ASSERT_EQ(cfg.buses.size(), 2U);
  EXPECT_EQ(cfg.buses[0].interface, "can0");  // defaults to the name
  EXPECT_EQ(cfg.buses[1].interface, "vcan7");
  EXPECT_EQ(cfg.buses[1].bitrate, 500000U);
  EXPECT_DOUBLE_EQ(cfg.buses[0].load_limit, 0.8);
  EXPECT_DOUBLE_EQ(cfg.buses[1].load_limit, 0.5);
  ASSERT_EQ(cfg.joints.size(), 2U);
  EXPECT_EQ(cfg.joints[1].bus, "can1");
  EXPECT_EQ(cfg.joints[1].node, 1);
  EXPECT_EQ(cfg.joints[1].line, 11);
  ASSERT_TRUE(cfg.imu.has_value());
  EXPECT_EQ(cfg.imu->node, 20);
  EXPECT_EQ(cfg.bus_index("can1"), 1U);
  EXPECT_EQ(cfg.bus_index("nope"), 2U);
}

TEST(RobotConfig, ShippedConfigurationsLoad) {
  for (const char* name : {"default.yaml", "fd.yaml"}) {
    const auto cfg = load_robot_config(std::string(ILCAN_SOURCE_DIR) + "/config/" + name);
    EXPECT_EQ(cfg.joints.size(), 6U) << name;
    EXPECT_TRUE(cfg.imu.has_value()) << name;
  }
}

TEST(RobotConfig, UnknownKeyIsAnErrorWithLineAndExpectedKeys) {
  std::string y = kGood;
  y.replace(y.find("load_limit: 0.5"), 15, "load_limmit: 0.5");
  const std::string m = error_of(y);
  EXPECT_NE(m.find("robot.yaml:8: buses[1].load_limmit: unknown key"), std::string::npos) << m;
  EXPECT_NE(m.find("load_limit"), std::string::npos) << m;
}

TEST(RobotConfig, DuplicateNodeOnABusIsAnError) {
  std::string y = kGood;
  y.replace(y.find("{name: j2, bus: can1, node: 1}"), 30, "{name: j2, bus: can0, node: 1}");
  const std::string m = error_of(y);
  EXPECT_NE(m.find("robot.yaml:11: joints[1].node: duplicate node id 1 on bus 'can0' (first used "
                   "at line 10)"),
            std::string::npos)
      << m;
}

TEST(RobotConfig, SameNodeOnDifferentBusesIsFine) {
  EXPECT_NO_THROW((void)parse_robot_config(kGood, "robot.yaml"));  // j1 and j2 are both node 1
}

TEST(RobotConfig, ImuSharesTheNodeIdSpace) {
  std::string y = kGood;
  y.replace(y.find("node: 20"), 8, "node: 1");
  EXPECT_NE(error_of(y).find("imu.node: duplicate node id 1 on bus 'can1'"), std::string::npos);
}

TEST(RobotConfig, OutOfRangeAndWrongTypesNameTheRange) {
  std::string y = kGood;
  y.replace(y.find("node: 1}"), 8, "node: 300}");
  EXPECT_NE(error_of(y).find("joints[0].node: expected an integer in [1, 127], found 300"),
            std::string::npos);
  y = kGood;
  y.replace(y.find("bitrate: 500000"), 15, "bitrate: fast");
  EXPECT_NE(error_of(y).find("buses[1].bitrate: expected an integer in [10000, 1000000], found "
                             "'fast'"),
            std::string::npos);
}

TEST(RobotConfig, MissingKeysAndUnknownBusAreAllReported) {
  const std::string m = error_of(R"(robot: r
buses:
  - {name: can0, bitrate: 1000000}
joints:
  - {name: j1, bus: can9, node: 1}
  - {name: j1, node: 2}
)");
  EXPECT_NE(m.find("control_period_us: missing"), std::string::npos) << m;
  EXPECT_NE(m.find("robot.yaml:5: joints[0].bus: unknown bus 'can9' (expected one of: can0)"),
            std::string::npos)
      << m;
  EXPECT_NE(m.find("joints[1].bus: missing"), std::string::npos) << m;
  EXPECT_NE(m.find("duplicate joint name 'j1'"), std::string::npos) << m;
}

TEST(RobotConfig, DuplicateBusAndBadFdRate) {
  const std::string m = error_of(R"(robot: r
control_period_us: 1000
buses:
  - {name: can0, bitrate: 1000000, fd_data_bitrate: 500000}
  - {name: can0, bitrate: 1000000}
joints:
  - {name: j1, bus: can0, node: 1}
)");
  EXPECT_NE(m.find("robot.yaml:4: buses[0].fd_data_bitrate: expected 0 (classic) or a data bit "
                   "rate >= the nominal bitrate 1000000"),
            std::string::npos)
      << m;
  EXPECT_NE(m.find("robot.yaml:5: buses[1].name: duplicate bus name 'can0' (first at line 4)"),
            std::string::npos)
      << m;
}

TEST(RobotConfig, BrokenYamlAndMissingFile) {
  EXPECT_NE(error_of("robot: [unclosed\n").find("robot.yaml:"), std::string::npos);
  EXPECT_NE(error_of("- a\n- b\n").find("expected a mapping"), std::string::npos);
  try {
    (void)load_robot_config("/nonexistent/robot.yaml");
    FAIL() << "expected ConfigError";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/robot.yaml: cannot open"),
              std::string::npos);
  }
}

}  // namespace
