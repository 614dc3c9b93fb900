#include "ilcan/config/robot_config.hpp"

#include <fstream>
#include <map>
#include <sstream>
#include <utility>

#include "yaml_reader.hpp"

namespace ilcan::config {

using detail::Problems;

namespace {

std::string join_lines(const std::vector<std::string>& v) {
  std::string s;
  for (const auto& l : v) s += (s.empty() ? "" : "\n") + l;
  return s;
}

void parse_buses(Problems& p, const YAML::Node& root, RobotConfig& cfg) {
  const YAML::Node buses = root["buses"];
  if (!buses.IsDefined()) {
    p.add(root, "buses", "missing (expected a list of buses)");
    return;
  }
  if (!buses.IsSequence() || buses.size() == 0) {
    p.add(buses, "buses", "expected a non-empty list of buses");
    return;
  }
  std::map<std::string, int> seen;
  for (std::size_t i = 0; i < buses.size(); ++i) {
    const YAML::Node b = buses[i];
    const std::string path = "buses[" + std::to_string(i) + "]";
    if (!b.IsMap()) {
      p.add(b, path, "expected a mapping with name, bitrate, ...");
      continue;
    }
    detail::check_keys(p, b, path, {"name", "interface", "bitrate", "fd_data_bitrate", "load_limit"});
    BusConfig bus;
    bus.line = detail::line_of(b);
    if (auto v = detail::get_string(p, b, path, "name", true)) bus.name = *v;
    bus.interface = detail::get_string(p, b, path, "interface", false).value_or(bus.name);
    if (auto v = detail::get_int(p, b, path, "bitrate", true, 10'000, 1'000'000))
      bus.bitrate = static_cast<std::uint32_t>(*v);
    if (auto v = detail::get_int(p, b, path, "fd_data_bitrate", false, 0, 12'000'000)) {
      bus.fd_data_bitrate = static_cast<std::uint32_t>(*v);
      if (bus.fd_data_bitrate != 0 && bus.fd_data_bitrate < bus.bitrate)
        p.add(b["fd_data_bitrate"], path + ".fd_data_bitrate",
              "expected 0 (classic) or a data bit rate >= the nominal bitrate " +
                  std::to_string(bus.bitrate));
    }
    if (auto v = detail::get_double(p, b, path, "load_limit", false, 0.01, 1.0))
      bus.load_limit = *v;
    if (!bus.name.empty()) {
      if (auto [it, fresh] = seen.emplace(bus.name, bus.line); !fresh)
        p.add(b["name"], path + ".name",
              "duplicate bus name '" + bus.name + "' (first at line " +
                  std::to_string(it->second) + ")");
    }
    cfg.buses.push_back(std::move(bus));
  }
}

void check_bus_ref(Problems& p, const RobotConfig& cfg, const YAML::Node& at,
                   const std::string& path, const std::string& bus) {
  if (bus.empty() || cfg.bus_index(bus) < cfg.buses.size()) return;
  std::string names;
  for (const auto& b : cfg.buses) names += (names.empty() ? "" : ", ") + b.name;
  p.add(at, path, "unknown bus '" + bus + "' (expected one of: " + names + ")");
}

}  // namespace

std::size_t RobotConfig::bus_index(std::string_view name) const noexcept {
  for (std::size_t i = 0; i < buses.size(); ++i)
    if (buses[i].name == name) return i;
  return buses.size();
}

ConfigError::ConfigError(std::vector<std::string> problems)
    : std::runtime_error(join_lines(problems)), problems_(std::move(problems)) {}

RobotConfig parse_robot_config(std::string_view yaml, const std::string& source) {
  Problems p(source);
  YAML::Node root;
  try {
    root = YAML::Load(std::string(yaml));
  } catch (const YAML::Exception& e) {
    p.add_line(e.mark.line + 1, "<yaml>", "not valid YAML: " + e.msg);
    throw ConfigError(p.list());
  }
  RobotConfig cfg;
  cfg.source = source;
  if (!root.IsMap()) {
    p.add_line(1, "<top>", "expected a mapping with robot, control_period_us, buses, joints");
    throw ConfigError(p.list());
  }
  detail::check_keys(p, root, "<top>", {"robot", "control_period_us", "buses", "joints", "imu"});
  if (auto v = detail::get_string(p, root, "<top>", "robot", true)) cfg.robot = *v;
  if (auto v = detail::get_int(p, root, "<top>", "control_period_us", true, 100, 100'000))
    cfg.control_period_us = static_cast<std::uint32_t>(*v);
  parse_buses(p, root, cfg);

  // Node ids are unique per bus (joints and IMU share the id space).
  std::map<std::pair<std::string, int>, int> node_lines;
  auto claim_node = [&](const YAML::Node& at, const std::string& path, const std::string& bus,
                        int node, int line) {
    if (bus.empty() || node == 0) return;
    if (auto [it, fresh] = node_lines.emplace(std::make_pair(bus, node), line); !fresh)
      p.add(at, path, "duplicate node id " + std::to_string(node) + " on bus '" + bus +
                          "' (first used at line " + std::to_string(it->second) + ")");
  };

  const YAML::Node joints = root["joints"];
  if (!joints.IsDefined()) {
    p.add(root, "joints", "missing (expected a list of joints)");
  } else if (!joints.IsSequence() || joints.size() == 0) {
    p.add(joints, "joints", "expected a non-empty list of joints");
  } else {
    std::map<std::string, int> names;
    for (std::size_t i = 0; i < joints.size(); ++i) {
      const YAML::Node j = joints[i];
      const std::string path = "joints[" + std::to_string(i) + "]";
      if (!j.IsMap()) {
        p.add(j, path, "expected a mapping with name, bus, node");
        continue;
      }
      detail::check_keys(p, j, path, {"name", "bus", "node"});
      JointConfig jc;
      jc.line = detail::line_of(j);
      if (auto v = detail::get_string(p, j, path, "name", true)) jc.name = *v;
      if (auto v = detail::get_string(p, j, path, "bus", true)) jc.bus = *v;
      if (auto v = detail::get_int(p, j, path, "node", true, 1, 127))
        jc.node = static_cast<std::uint8_t>(*v);
      check_bus_ref(p, cfg, j["bus"], path + ".bus", jc.bus);
      claim_node(j["node"], path + ".node", jc.bus, jc.node, jc.line);
      if (!jc.name.empty()) {
        if (auto [it, fresh] = names.emplace(jc.name, jc.line); !fresh)
          p.add(j["name"], path + ".name", "duplicate joint name '" + jc.name +
                                               "' (first at line " + std::to_string(it->second) +
                                               ")");
      }
      cfg.joints.push_back(std::move(jc));
    }
  }

  if (const YAML::Node imu = root["imu"]; imu.IsDefined()) {
    if (!imu.IsMap()) {
      p.add(imu, "imu", "expected a mapping with bus, node");
    } else {
      detail::check_keys(p, imu, "imu", {"bus", "node"});
      ImuConfig ic;
      ic.line = detail::line_of(imu);
      if (auto v = detail::get_string(p, imu, "imu", "bus", true)) ic.bus = *v;
      if (auto v = detail::get_int(p, imu, "imu", "node", true, 1, 127))
        ic.node = static_cast<std::uint8_t>(*v);
      check_bus_ref(p, cfg, imu["bus"], "imu.bus", ic.bus);
      claim_node(imu["node"], "imu.node", ic.bus, ic.node, ic.line);
      cfg.imu = ic;
    }
  }

  if (!p.list().empty()) throw ConfigError(p.list());
  return cfg;
}

RobotConfig load_robot_config(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ConfigError({path + ": cannot open the robot configuration file"});
  std::ostringstream ss;
  ss << in.rdbuf();
  return parse_robot_config(ss.str(), path);
}

}  // namespace ilcan::config
