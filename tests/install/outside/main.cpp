// Uses the installed ilcan: parse a candump line, re-emit it, and time it on the wire.
#include <cstdio>
#include <string>

#include "ilcan/config/robot_config.hpp"
#include "ilcan/drivers/bus_load.hpp"
#include "ilcan/drivers/candump_log.hpp"

int main() {
  const std::string line = "(1700000000.000001) can0 123#1122334455667788\n";
  const auto log = ilcan::drivers::parse_candump(line);
  if (log.entries.size() != 1 || ilcan::drivers::format_candump(log) != line) {
    std::fprintf(stderr, "outside: candump round trip failed\n");
    return 1;
  }
  const auto ns = ilcan::drivers::wire_time_ns(log.entries[0].frame, {1'000'000, 0});
  const auto cfg = ilcan::config::parse_robot_config(
      "robot: r\ncontrol_period_us: 1000\nbuses: [{name: can0, bitrate: 1000000}]\n"
      "joints: [{name: j1, bus: can0, node: 1}]\n",
      "inline");
  std::printf("outside: round trip ok, 8-byte frame %lld ns at 1 Mbit/s, robot '%s'\n",
              static_cast<long long>(ns), cfg.robot.c_str());
  return ns == 135000 ? 0 : 1;
}
