// ilcan busload CONFIG — per-bus worst-case budget of one control cycle.
#include <cstdio>
#include <string>

#include "commands.hpp"
#include "ilcan/config/robot_config.hpp"
#include "ilcan/drivers/bus_load.hpp"
#include "ilcan/rt/bus_plan.hpp"

namespace ilcan::app {
namespace {

std::string rate_text(std::uint32_t bps) {
  char buf[32];
  if (bps % 1'000'000 == 0) {
    std::snprintf(buf, sizeof buf, "%u Mbit/s", bps / 1'000'000);
  } else {
    std::snprintf(buf, sizeof buf, "%u kbit/s", bps / 1000);
  }
  return buf;
}

int run_busload(const std::string& path, bool verbose) {
  const config::RobotConfig cfg = config::load_robot_config(path);
  const auto plan = rt::cycle_plan(cfg);
  std::printf("robot %s, control period %u us, worst-case bit stuffing\n", cfg.robot.c_str(),
              cfg.control_period_us);
  std::printf("%-8s %-10s %-22s %6s %10s %7s %6s  %s\n", "bus", "interface", "bit rate", "frames",
              "busy [us]", "load", "limit", "verdict");
  int over = 0;
  for (std::size_t b = 0; b < cfg.buses.size(); ++b) {
    const auto& bus = cfg.buses[b];
    const drivers::CycleLoad& load = plan[b].load;
    std::string rate = rate_text(bus.bitrate);
    if (bus.fd_data_bitrate != 0) rate += " / FD " + rate_text(bus.fd_data_bitrate);
    const bool bad = load.fraction > bus.load_limit;
    over += bad ? 1 : 0;
    std::printf("%-8s %-10s %-22s %6zu %10.1f %6.1f%% %5.0f%%  %s\n", bus.name.c_str(),
                bus.interface.c_str(), rate.c_str(), plan[b].frames.size(), load.busy_ns / 1000.0,
                100.0 * load.fraction, 100.0 * bus.load_limit, bad ? "OVER LIMIT" : "ok");
    if (verbose) {
      for (const auto& f : plan[b].frames)
        std::printf("           0x%03X  %2u bytes%s  %7.1f us\n", f.id, f.len, f.fd() ? " FD" : "   ",
                    static_cast<double>(drivers::wire_time_ns(f, plan[b].timing)) / 1000.0);
    }
  }
  std::fflush(stdout);
  if (over > 0) rt::check_bus_budget(cfg);  // throws, naming file:line of every bus over
  std::printf("all %zu bus(es) within their limits\n", cfg.buses.size());
  return 0;
}

}  // namespace

void add_busload_command(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "busload",
      "Per-bus budget of one control cycle of a robot configuration: the worst-case wire time "
      "(with bit stuffing) of the SYNC and every drive's and the IMU's PDOs, against the bus's "
      "load limit (default 80 % of the period). Exits with 1 and says which bus when a bus is "
      "over its limit.");
  static std::string path;
  static bool verbose = false;
  cmd->add_option("config", path, "robot configuration YAML (e.g. config/default.yaml)")
      ->required()
      ->check(CLI::ExistingFile);
  cmd->add_flag("-v,--verbose", verbose, "list every frame with its wire time");
  cmd->callback([] {
    if (run_busload(path, verbose) != 0) throw UserError("busload failed");
  });
}

}  // namespace ilcan::app
