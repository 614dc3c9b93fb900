// LearnState as YAML, written atomically.
#include "ilcan/ilc/learn_state.hpp"

#include <charconv>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include <yaml-cpp/yaml.h>

#include "ilcan/io/atomic_file.hpp"
#include "ilcan/io/read_file.hpp"

namespace ilcan::ilc {
namespace {

std::string num(double v) {
  if (std::isinf(v)) return v > 0 ? ".inf" : "-.inf";
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, r.ptr);
}

template <typename T>
T get(const YAML::Node& n, const char* key, const std::string& where) {
  const YAML::Node v = n[key];
  if (!v) throw LearnStateError(where + ": missing key '" + key + "'");
  try {
    return v.as<T>();
  } catch (const YAML::Exception& e) {
    throw LearnStateError(where + ":" + std::to_string(v.Mark().line + 1) + ": key '" + key +
                          "': " + e.what());
  }
}

// Known keys only, each once: yaml-cpp would take the first of a key given twice.
void only_keys(const YAML::Node& n, const std::set<std::string>& keys, const std::string& where) {
  std::map<std::string, int> seen;
  for (const auto& kv : n) {
    const int line = kv.first.Mark().line + 1;
    if (!kv.first.IsScalar())  // `[1]: x` or `{a: b}: x` (found by ilcan_learn_state_fuzz)
      throw LearnStateError(where + ":" + std::to_string(line) + ": expected a key name");
    const std::string k = kv.first.Scalar();
    if (!keys.count(k))
      throw LearnStateError(where + ":" + std::to_string(line) + ": unknown key '" + k + "'");
    if (const auto [it, fresh] = seen.emplace(k, line); !fresh) {
      throw LearnStateError(where + ":" + std::to_string(line) + ": key '" + k +
                            "' given twice (first on line " + std::to_string(it->second) +
                            "; YAML keys are unique)");
    }
  }
}

}  // namespace

LearnState initial_learn_state(Setting s) {
  LearnState st;
  st.setting = s;
  return st;
}

std::string format_learn_state(const LearnState& s) {
  std::ostringstream o;
  o << "# ilcan learn state\n"
    << "format_version: " << kLearnStateFormatVersion << "\n"
    << "setting: \"" << to_string(s.setting) << "\"\n"
    << "iteration: " << s.iteration << "\n"
    << "joints:\n";
  for (const JointLearnState& j : s.joints) {
    o << "  - {gamma_u: " << num(j.gamma_u) << ", gamma_r: " << num(j.gamma_r)
      << ", ep_norm2: " << num(j.ep_norm2) << ", e0_inf: " << num(j.e0_inf)
      << ", best_rms: " << num(j.best_rms) << ", best_iteration: " << j.best_iteration << "}\n";
  }
  return o.str();
}

std::string format_learn_state_line(const LearnState& s) {
  std::ostringstream o;
  o << "{format_version: " << kLearnStateFormatVersion << ", setting: \"" << to_string(s.setting)
    << "\", iteration: " << s.iteration << ", joints: [";
  for (std::size_t i = 0; i < s.joints.size(); ++i) {
    const JointLearnState& j = s.joints[i];
    o << (i ? ", " : "") << "{gamma_u: " << num(j.gamma_u) << ", gamma_r: " << num(j.gamma_r)
      << ", ep_norm2: " << num(j.ep_norm2) << ", e0_inf: " << num(j.e0_inf)
      << ", best_rms: " << num(j.best_rms) << ", best_iteration: " << j.best_iteration << "}";
  }
  o << "]}";
  return o.str();
}

std::optional<LearnState> learn_state_of(const control::Tables& t) {
  if (t.header.learn_state.empty()) return std::nullopt;
  const std::string source =
      (t.origin.source.empty() ? std::string("tables") : t.origin.source) +
      (t.origin.learn_state_line > 0 ? ":" + std::to_string(t.origin.learn_state_line) : "") +
      ": learn_state";
  LearnState s = parse_learn_state(t.header.learn_state, source);
  if (s.iteration != t.header.iteration) {
    throw LearnStateError(source + ": iteration " + std::to_string(s.iteration) +
                          ", expected the tables' iteration " +
                          std::to_string(t.header.iteration));
  }
  return s;
}

LearnState parse_learn_state(const std::string& text, const std::string& source) {
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw LearnStateError(source + ": not YAML: " + e.what());
  }
  if (!root.IsMap()) throw LearnStateError(source + ": expected a mapping at the top");
  only_keys(root, {"format_version", "setting", "iteration", "joints"}, source);
  const int version = get<int>(root, "format_version", source);
  if (version != kLearnStateFormatVersion) {
    throw LearnStateError(source + ": format_version " + std::to_string(version) +
                          ", expected " + std::to_string(kLearnStateFormatVersion));
  }
  LearnState s;
  try {
    s.setting = parse_setting(get<std::string>(root, "setting", source));
  } catch (const std::invalid_argument& e) {
    throw LearnStateError(source + ": setting: " + e.what());
  }
  s.iteration = get<std::uint32_t>(root, "iteration", source);
  const YAML::Node js = root["joints"];
  if (!js || !js.IsSequence() || js.size() != static_cast<std::size_t>(model::kJoints)) {
    throw LearnStateError(source + ": 'joints' must be a list of " +
                          std::to_string(model::kJoints) + " entries");
  }
  for (std::size_t i = 0; i < js.size(); ++i) {
    const std::string where = source + ": joints[" + std::to_string(i) + "]";
    const YAML::Node n = js[i];
    if (!n.IsMap()) throw LearnStateError(where + ": expected a mapping");
    only_keys(n, {"gamma_u", "gamma_r", "ep_norm2", "e0_inf", "best_rms", "best_iteration"},
              where);
    JointLearnState& j = s.joints[i];
    j.gamma_u = get<double>(n, "gamma_u", where);
    j.gamma_r = get<double>(n, "gamma_r", where);
    j.ep_norm2 = get<double>(n, "ep_norm2", where);
    j.e0_inf = get<double>(n, "e0_inf", where);
    j.best_rms = get<double>(n, "best_rms", where);
    j.best_iteration = get<std::uint32_t>(n, "best_iteration", where);
    const bool ok = std::isfinite(j.gamma_u) && j.gamma_u > 0 && j.gamma_u <= 1 &&
                    std::isfinite(j.gamma_r) && j.gamma_r >= 0 && j.gamma_r <= 1 &&
                    std::isfinite(j.ep_norm2) && j.ep_norm2 >= 0 && std::isfinite(j.e0_inf) &&
                    j.e0_inf >= 0 && !std::isnan(j.best_rms) && j.best_rms >= 0;
    if (!ok) {
      throw LearnStateError(where + ": expected 0 < gamma_u <= 1, 0 <= gamma_r <= 1 and finite "
                                    "norms >= 0 (best_rms may be .inf)");
    }
  }
  return s;
}

LearnState read_learn_state(const std::string& path) {
  try {
    return parse_learn_state(io::read_file(path, io::kMaxTextFile, "learn state file"), path);
  } catch (const io::ReadError& e) {
    throw LearnStateError(e.what());
  }
}

void write_learn_state(const std::string& path, const LearnState& state) {
  io::write_file_atomically(path, format_learn_state(state));
}

}  // namespace ilcan::ilc
