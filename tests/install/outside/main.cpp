// Uses the installed ilcan: parse a candump line, re-emit it, time it on the wire, and load
// the installed default robot configuration (argv[1]) with its bus budget.
#include <cstdio>
#include <exception>
#include <string>

#include "ilcan/config/robot_config.hpp"
#include "ilcan/drivers/bus_load.hpp"
#include "ilcan/drivers/candump_log.hpp"
#include "ilcan/rt/bus_plan.hpp"

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: outside_ilcan <prefix>/share/ilcan/config/default.yaml\n");
    return 2;
  }
  try {
    const std::string line = "(1700000000.000001) can0 123#1122334455667788\n";
    const auto log = ilcan::drivers::parse_candump(line);
    if (log.entries.size() != 1 || ilcan::drivers::format_candump(log) != line) {
      std::fprintf(stderr, "outside: candump round trip failed\n");
      return 1;
    }
    const auto ns = ilcan::drivers::wire_time_ns(log.entries[0].frame, {1'000'000, 0});
    const auto cfg = ilcan::config::load_robot_config(argv[1]);
    ilcan::rt::check_bus_budget(cfg);
    std::printf("outside: round trip ok, 8-byte frame %lld ns at 1 Mbit/s, robot '%s' with %zu "
                "joints within its bus budget\n",
                static_cast<long long>(ns), cfg.robot.c_str(), cfg.joints.size());
    return ns == 135000 && cfg.joints.size() == 6 ? 0 : 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "outside: %s\n", e.what());
    return 1;
  }
}
