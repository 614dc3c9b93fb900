// `--realism-off` / `--realism-only` of `ilcan sim` and `ilcan experiment` (commands.hpp).
#include <stdexcept>
#include <string>
#include <vector>

#include "commands.hpp"
#include "ilcan/sim/realism.hpp"

namespace ilcan::app {

namespace {
std::string effect_list() {
  std::string s;
  for (const std::string_view n : sim::realism_effects()) s += (s.empty() ? "" : ", ") + std::string(n);
  return s;
}
}  // namespace

void RealismEffectFlags::add_to(CLI::App* cmd) {
  cmd->add_option("--realism-off", off,
                  "Switch these effects of the --realism preset off, comma separated (README, "
                  "\"How real the virtual robot is\"): " + effect_list())
      ->delimiter(',');
  cmd->add_option("--realism-only", only,
                  "Keep only these effects of the preset, comma separated (e.g. --realism real "
                  "--realism-only imu-filter: ideal plus the IMU's FIR)")
      ->delimiter(',');
}

std::vector<std::string> RealismEffectFlags::effects_off(const char* command) const {
  if (!off.empty() && !only.empty())
    throw UserError(std::string(command) + ": --realism-off and --realism-only together; give one");
  try {
    if (!only.empty()) return sim::all_effects_but(only);
    sim::RealismOptions probe;
    sim::switch_off(probe, off);  // checks the names
    return off;
  } catch (const std::invalid_argument& e) {
    throw UserError(std::string(command) + " --realism-" + (only.empty() ? "off" : "only") +
                    ": " + e.what());
  }
}

}  // namespace ilcan::app
