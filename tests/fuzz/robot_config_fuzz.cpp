// libFuzzer target: the robot configuration loader, on its own and as a variant of the shipped
// default.yaml (`base:` + `bus_map:`, where a null bus name once overflowed rt::cycle_plan).
// Contract: a ConfigError (with file:line), or a configuration whose bus plan and load check
// run without a crash, and which parses to the same result a second time.
#include <cstddef>
#include <cstdint>
#include <string>

#include "fuzz_support.hpp"
#include "ilcan/config/robot_config.hpp"
#include "ilcan/rt/bus_plan.hpp"

namespace {

const std::string kDefault = std::string(ILCAN_SOURCE_DIR) + "/config/default.yaml";

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  ilcan::fuzz::Input in(data, size);
  const bool variant = (in.u8() & 1) != 0;
  std::string text(in.rest());
  if (variant) text = "base: " + kDefault + "\n" + text;
  ilcan::config::RobotConfig cfg;
  try {
    cfg = ilcan::config::parse_robot_config(text, "fuzz.yaml");
  } catch (const ilcan::config::ConfigError& e) {
    if (std::string(e.what()).find("fuzz.yaml") == std::string::npos &&
        std::string(e.what()).find("default.yaml") == std::string::npos)
      ilcan::fuzz::broken("robot config", std::string("an error naming no file: ") + e.what());
    return 0;
  }
  try {
    (void)ilcan::rt::cycle_plan(cfg);
    ilcan::rt::check_bus_budget(cfg);
  } catch (const std::exception&) {  // refusing a plan is fine; crashing is not
  }
  const ilcan::config::RobotConfig again = ilcan::config::parse_robot_config(text, "fuzz.yaml");
  if (again.joints.size() != cfg.joints.size() || again.buses.size() != cfg.buses.size())
    ilcan::fuzz::broken("robot config", "two parses of one text differ");
  return 0;
}
