// LearnState as YAML, written atomically.
#include "ilcan/ilc/learn_state.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

#include <yaml-cpp/yaml.h>

namespace ilcan::ilc {
namespace {

std::string num(double v) {
  if (std::isinf(v)) return v > 0 ? ".inf" : "-.inf";
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, r.ptr);
}

[[noreturn]] void sys_fail(const char* call, const std::string& path) {
  throw LearnStateError(std::string("write_learn_state: ") + call + "(" + path +
                        ") failed: " + std::strerror(errno));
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

void only_keys(const YAML::Node& n, const std::set<std::string>& keys, const std::string& where) {
  for (const auto& kv : n) {
    const std::string k = kv.first.as<std::string>();
    if (!keys.count(k)) {
      throw LearnStateError(where + ":" + std::to_string(kv.first.Mark().line + 1) +
                            ": unknown key '" + k + "'");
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
  std::ifstream in(path);
  if (!in) throw LearnStateError("read_learn_state: cannot open " + path);
  std::stringstream buf;
  buf << in.rdbuf();
  return parse_learn_state(buf.str(), path);
}

void write_learn_state(const std::string& path, const LearnState& state) {
  static std::atomic<unsigned> counter{0};
  const std::filesystem::path p(path);
  const std::filesystem::path dir = p.has_parent_path() ? p.parent_path() : ".";
  const std::string temp = (dir / ("." + p.filename().string() + ".tmp." +
                                   std::to_string(::getpid()) + "." +
                                   std::to_string(counter++)))
                               .string();
  const std::string text = format_learn_state(state);
  const int fd = ::open(temp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
  if (fd < 0) sys_fail("open", temp);
  std::size_t done = 0;
  while (done < text.size()) {
    const ssize_t w = ::write(fd, text.data() + done, text.size() - done);
    if (w < 0) {
      if (errno == EINTR) continue;
      const int err = errno;
      ::close(fd);
      ::unlink(temp.c_str());
      errno = err;
      sys_fail("write", temp);
    }
    done += static_cast<std::size_t>(w);
  }
  if (::fsync(fd) != 0) {
    const int err = errno;
    ::close(fd);
    ::unlink(temp.c_str());
    errno = err;
    sys_fail("fsync", temp);
  }
  if (::close(fd) != 0) {
    const int err = errno;
    ::unlink(temp.c_str());
    errno = err;
    sys_fail("close", temp);
  }
  if (::rename(temp.c_str(), path.c_str()) != 0) {
    const int err = errno;
    ::unlink(temp.c_str());
    errno = err;
    sys_fail("rename", path);
  }
  const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd < 0) sys_fail("open", dir.string());
  const int rc = ::fsync(dfd);
  ::close(dfd);
  if (rc != 0) sys_fail("fsync", dir.string());
}

}  // namespace ilcan::ilc
