#include "trace_buses.hpp"

#include "commands.hpp"

namespace ilcan::app {

std::vector<std::string> trace_bus_names(const config::RobotConfig& cfg,
                                         const std::string& bus_map,
                                         const std::string& config_path) {
  std::vector<std::string> names;
  if (bus_map.empty()) {
    for (const auto& b : cfg.buses) names.push_back(b.interface);
    return names;
  }
  std::string cur;
  for (char c : bus_map) {
    if (c == ',') {
      names.push_back(cur);
      cur.clear();
    } else {
      cur += c;
    }
  }
  if (!cur.empty()) names.push_back(cur);
  if (names.size() != cfg.buses.size())
    throw UserError("--bus names " + std::to_string(names.size()) + " interface(s), " +
                    config_path + " has " + std::to_string(cfg.buses.size()) + " bus(es)");
  return names;
}

}  // namespace ilcan::app
