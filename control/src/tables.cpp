// The tables file: reader, checks against a robot configuration, atomic writer (tables.hpp).
#include "ilcan/control/tables.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <sstream>
#include <string_view>
#include <system_error>
#include <utility>

#include "ilcan/io/atomic_file.hpp"
#include "ilcan/io/read_file.hpp"

namespace ilcan::control {
namespace {

constexpr std::string_view kMagic = "# ilcan tables";
constexpr std::uint64_t kMaxSamples = 100'000'000;  // 28 h at 1 kHz: a sanity bound only
// |τ_nl| beyond twice the torque limit: τ_ff = F2·q̄ + τ_nl could stay within the limit only
// if F2·q̄ cancelled more than a whole limit's worth of it. A sanity bound, not physics.
constexpr double kMaxTorqueUpdate = 2.0;

std::string join_lines(const std::vector<std::string>& v) {
  std::string s;
  for (const auto& p : v) {
    if (!s.empty()) s += '\n';
    s += p;
  }
  return s;
}

//! Collects problems; lists the first kTablesMaxProblems and counts the rest.
class Problems {
 public:
  void add(std::string p) {
    ++total_;
    if (list_.size() < kTablesMaxProblems) list_.push_back(std::move(p));
  }
  [[nodiscard]] bool any() const noexcept { return total_ > 0; }
  void raise_if_any() {
    if (total_ == 0) return;
    if (total_ > list_.size())
      list_.push_back("... and " + std::to_string(total_ - list_.size()) + " more problem(s)");
    throw TablesError(std::move(list_));
  }

 private:
  std::vector<std::string> list_;
  std::size_t total_ = 0;
};

//! Shortest text that reads back to the same double (%g style: 0.0005, not 5e-04).
std::string num(double v) {
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof buf, v, std::chars_format::general);
  return std::string(buf, r.ptr);
}

//! A computed bound for a message: 12 significant digits (356.052, not 356.05199999999996).
std::string lim(double v) {
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof buf, v, std::chars_format::general, 12);
  return std::string(buf, r.ptr);
}

//! "file:line: " (or "file: " / "tables: " when unknown).
std::string where(const std::string& source, int line) {
  std::string s = source.empty() ? std::string("tables") : source;
  if (line > 0) s += ":" + std::to_string(line);
  return s + ": ";
}

//! A bounded, printable quote of what was found.
std::string quote(std::string_view s) {
  constexpr std::size_t kMax = 60;
  std::string q = "'";
  for (const char c : s.substr(0, kMax)) q += (c >= 0x20 && c < 0x7f) ? c : '?';
  if (s.size() > kMax) q += "...";
  return q + "'";
}

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  return s;
}

template <typename Int>
bool parse_int(std::string_view s, Int& out) {
  const auto r = std::from_chars(s.data(), s.data() + s.size(), out);
  return r.ec == std::errc() && r.ptr == s.data() + s.size() && !s.empty();
}

bool parse_double(std::string_view s, double& out) {
  const auto r = std::from_chars(s.data(), s.data() + s.size(), out);
  return r.ec == std::errc() && r.ptr == s.data() + s.size() && !s.empty();
}

//! Column names in file order.
std::vector<std::string> column_names(std::size_t n) {
  std::vector<std::string> c;
  c.reserve(1 + 4 * n);
  c.emplace_back("t_s");
  for (const char* stem : {"qref_rad_", "tauff_Nm_", "rq_rad_", "taunl_Nm_"})
    for (std::size_t i = 1; i <= n; ++i) c.push_back(stem + std::to_string(i));
  return c;
}

bool time_on_grid(double t, std::size_t j, double period_s) {
  return std::fabs(t - static_cast<double>(j) * period_s) <= 1e-6 * period_s;
}

//! A name that survives the `# key: value` line unchanged.
bool good_name(const std::string& s) {
  if (s.empty() || trim(s).size() != s.size()) return false;
  return std::all_of(s.begin(), s.end(),
                     [](char c) { return static_cast<unsigned char>(c) >= 0x20 && c != 0x7f; });
}

//! Header values this format can carry. Returns false when the sizes they imply are unusable.
bool check_header(const TablesHeader& h, const std::string& source, Problems& p) {
  const std::string w = where(source, 0);
  if (h.format_version != kTablesFormatVersion) {
    p.add(w + "format_version: expected " + std::to_string(kTablesFormatVersion) + ", found " +
          std::to_string(h.format_version));
  }
  if (!good_name(h.robot)) {
    p.add(w +
          "robot: expected a non-empty name without control characters or surrounding "
          "spaces, found " +
          quote(h.robot));
  }
  if (!good_name(h.trajectory)) {
    p.add(w +
          "trajectory: expected a non-empty name without control characters or "
          "surrounding spaces, found " +
          quote(h.trajectory));
  }
  if (!(std::isfinite(h.sample_period_s) && h.sample_period_s > 0))
    p.add(w + "sample_period_s: expected a finite period > 0 s, found " + num(h.sample_period_s));
  if (!h.learn_state.empty() && !good_name(h.learn_state)) {
    p.add(w + "learn_state: expected one line without control characters or surrounding "
              "spaces");
  }
  bool sizes_ok = true;
  if (h.joints < 1 || h.joints > kTablesMaxJoints) {
    p.add(w + "joints: expected 1.." + std::to_string(kTablesMaxJoints) + ", found " +
          std::to_string(h.joints));
    sizes_ok = false;
  }
  if (h.samples < 1 || h.samples > kMaxSamples) {
    p.add(w + "samples: expected 1.." + std::to_string(kMaxSamples) + ", found " +
          std::to_string(h.samples));
    sizes_ok = false;
  }
  return sizes_ok;
}

//! The header, and the sizes of the columns against it. No file lines: used on tables in
//! memory (writer, check_tables) where the sizes are the caller's.
void check_shape(const Tables& t, Problems& p) {
  const TablesHeader& h = t.header;
  const std::string w = where(t.origin.source, 0);
  if (!check_header(h, t.origin.source, p)) return;
  const auto size = [&](const char* name, std::size_t got, std::size_t want) {
    if (got != want) {
      p.add(w + "column " + name + ": expected " + std::to_string(want) + " values (" +
            std::to_string(h.samples) + " samples x " +
            (want == h.samples ? std::string("1") : std::to_string(h.joints)) + "), found " +
            std::to_string(got));
    }
  };
  size("time_s", t.time_s.size(), h.samples);
  size("reference_rad", t.reference_rad.size(), h.samples * h.joints);
  size("feedforward_Nm", t.feedforward_Nm.size(), h.samples * h.joints);
  size("r_q_rad", t.r_q_rad.size(), h.samples * h.joints);
  size("tau_nl_Nm", t.tau_nl_Nm.size(), h.samples * h.joints);
}

//! Every value finite, the time grid; t must have passed check_shape.
void check_values(const Tables& t, Problems& p) {
  const TablesHeader& h = t.header;
  const auto names = column_names(h.joints);
  const auto line_of = [&](std::size_t j) {
    return t.origin.first_data_line > 0 ? t.origin.first_data_line + static_cast<int>(j) : 0;
  };
  const std::vector<double>* cols[] = {&t.reference_rad, &t.feedforward_Nm, &t.r_q_rad,
                                       &t.tau_nl_Nm};
  for (std::size_t j = 0; j < h.samples; ++j) {
    const std::string w = where(t.origin.source, line_of(j)) + "sample " + std::to_string(j);
    const double tj = t.time_s[j];
    if (!std::isfinite(tj)) {
      p.add(w + ", column t_s: expected a finite number, found " + num(tj));
    } else if (std::isfinite(h.sample_period_s) && h.sample_period_s > 0 &&
               !time_on_grid(tj, j, h.sample_period_s)) {
      p.add(w + ", column t_s: expected j*T = " + lim(static_cast<double>(j) * h.sample_period_s) +
            " s (the grid of sample_period_s " + num(h.sample_period_s) + " s, from 0), found " +
            num(tj));
    }
    for (std::size_t c = 0; c < 4; ++c) {
      for (std::size_t i = 0; i < h.joints; ++i) {
        const double v = (*cols[c])[j * h.joints + i];
        if (!std::isfinite(v)) {
          p.add(w + ", column " + names[1 + c * h.joints + i] +
                ": expected a finite number, found " + num(v));
        }
      }
    }
  }
}

}  // namespace

TablesError::TablesError(std::vector<std::string> problems)
    : std::runtime_error(join_lines(problems)), problems_(std::move(problems)) {}

std::string tables_column_line(std::size_t joints) {
  std::string s;
  for (const auto& c : column_names(joints)) {
    if (!s.empty()) s += ',';
    s += c;
  }
  return s;
}

Tables Tables::zeros(const TablesHeader& header) {
  {
    Problems p;
    check_header(header, "", p);
    p.raise_if_any();
  }
  Tables t;
  t.header = header;
  const std::size_t mn = header.samples * header.joints;
  t.time_s.resize(header.samples);
  for (std::size_t j = 0; j < header.samples; ++j)
    t.time_s[j] = static_cast<double>(j) * header.sample_period_s;
  t.reference_rad.assign(mn, 0.0);
  t.feedforward_Nm.assign(mn, 0.0);
  t.r_q_rad.assign(mn, 0.0);
  t.tau_nl_Nm.assign(mn, 0.0);
  return t;
}

TablesView Tables::view() const noexcept {
  return TablesView{header.joints, header.samples, header.sample_period_s,
                    std::span<const double>(reference_rad),
                    std::span<const double>(feedforward_Nm)};
}

Tables parse_tables(std::string_view text, const std::string& source) {
  Tables t;
  t.origin.source = source;
  Problems p;

  // Lines, 1-based, without '\n' (and a '\r' before it).
  std::vector<std::string_view> lines;
  for (std::size_t pos = 0; pos < text.size();) {
    std::size_t end = text.find('\n', pos);
    if (end == std::string_view::npos) end = text.size();
    std::string_view l = text.substr(pos, end - pos);
    if (!l.empty() && l.back() == '\r') l.remove_suffix(1);
    lines.push_back(l);
    pos = end + 1;
  }
  const auto at = [&](std::size_t idx) { return where(source, static_cast<int>(idx + 1)); };

  if (lines.empty() || lines[0] != kMagic) {
    p.add(where(source, 1) + "expected the first line '" + std::string(kMagic) + "', found " +
          (lines.empty() ? std::string("an empty file") : quote(lines[0])));
    p.raise_if_any();
  }

  // Header.
  enum Key {
    kVersion, kRobot, kTrajectory, kPeriod, kJoints, kIteration, kSamples, kLearnState, kKeys
  };
  constexpr int kRequiredKeys = kLearnState;  // the keys before it must be there
  constexpr const char* kKeyNames[kKeys] = {"format_version",  "robot",  "trajectory",
                                            "sample_period_s", "joints", "iteration",
                                            "samples",         "learn_state"};
  int key_line[kKeys] = {};
  bool key_ok[kKeys] = {};
  std::size_t k = 1;
  for (; k < lines.size() && !lines[k].empty() && lines[k][0] == '#'; ++k) {
    const std::string_view l = lines[k];
    if (l.size() >= 2 && l[1] == '#') continue;  // free comment
    const std::size_t colon = l.find(':');
    if (colon == std::string_view::npos) {
      p.add(at(k) + "expected a header line '# key: value' (or a '##' comment), found " + quote(l));
      continue;
    }
    const std::string_view key = trim(l.substr(1, colon - 1));
    const std::string_view value = trim(l.substr(colon + 1));
    int id = -1;
    for (int i = 0; i < kKeys; ++i)
      if (key == kKeyNames[i]) id = i;
    if (id < 0) {
      p.add(at(k) + "unknown header key " + quote(key) +
            " (expected format_version, robot, trajectory, sample_period_s, joints, iteration, "
            "samples, learn_state)");
      continue;
    }
    if (key_line[id] != 0) {
      p.add(at(k) + "duplicate header key '" + kKeyNames[id] + "' (first on line " +
            std::to_string(key_line[id]) + ")");
      continue;
    }
    key_line[id] = static_cast<int>(k + 1);
    const std::string w = at(k) + kKeyNames[id] + ": ";
    TablesHeader& h = t.header;
    switch (id) {
      case kVersion:
        if (parse_int(value, h.format_version) && h.format_version == kTablesFormatVersion) {
          key_ok[id] = true;
        } else {
          p.add(w + "expected " + std::to_string(kTablesFormatVersion) + ", found " + quote(value));
        }
        break;
      case kRobot:
      case kTrajectory:
        (id == kRobot ? h.robot : h.trajectory) = std::string(value);
        key_ok[id] = !value.empty();
        if (value.empty()) p.add(w + "expected a name, found nothing");
        break;
      case kPeriod:
        key_ok[id] = parse_double(value, h.sample_period_s) && std::isfinite(h.sample_period_s) &&
                     h.sample_period_s > 0;
        if (!key_ok[id]) p.add(w + "expected a finite period > 0 s, found " + quote(value));
        break;
      case kJoints:
        key_ok[id] = parse_int(value, h.joints) && h.joints >= 1 && h.joints <= kTablesMaxJoints;
        if (!key_ok[id]) {
          p.add(w + "expected a joint count 1.." + std::to_string(kTablesMaxJoints) + ", found " +
                quote(value));
        }
        break;
      case kIteration:
        key_ok[id] = parse_int(value, h.iteration);
        if (!key_ok[id]) p.add(w + "expected an iteration 0..4294967295, found " + quote(value));
        break;
      case kSamples:
        key_ok[id] = parse_int(value, h.samples) && h.samples >= 1 && h.samples <= kMaxSamples;
        if (!key_ok[id]) {
          p.add(w + "expected a sample count 1.." + std::to_string(kMaxSamples) + ", found " +
                quote(value));
        }
        break;
      case kLearnState:
        h.learn_state = std::string(value);
        key_ok[id] = !value.empty();
        if (value.empty()) p.add(w + "expected the learn state, found nothing");
        break;
      default:
        break;
    }
  }
  t.origin.learn_state_line = key_line[kLearnState];
  t.origin.robot_line = key_line[kRobot];
  t.origin.period_line = key_line[kPeriod];
  t.origin.joints_line = key_line[kJoints];
  for (int i = 0; i < kRequiredKeys; ++i) {
    if (key_line[i] == 0)
      p.add(at(std::min(k, lines.size() - 1)) + "missing header key '" + kKeyNames[i] + "'");
  }
  if (!key_ok[kJoints] || k >= lines.size()) {
    if (k >= lines.size())
      p.add(at(lines.size() - 1) + "expected the column line, found the end of the file");
    p.raise_if_any();
  }

  // Column line.
  const std::size_t n = t.header.joints;
  const std::size_t ncol = 1 + 4 * n;
  const auto names = column_names(n);
  {
    std::vector<std::string_view> found;
    for (std::size_t pos = 0;;) {
      const std::size_t c = lines[k].find(',', pos);
      found.push_back(trim(lines[k].substr(pos, c == std::string_view::npos ? c : c - pos)));
      if (c == std::string_view::npos) break;
      pos = c + 1;
    }
    if (found.size() != ncol) {
      p.add(at(k) + "expected the column line of " + std::to_string(n) + " joints (" +
            std::to_string(ncol) + " columns: " + names[0] + "," + names[1] + ",...," +
            names.back() + "), found " + std::to_string(found.size()) +
            " columns: " + quote(lines[k]));
    } else {
      for (std::size_t c = 0; c < ncol; ++c) {
        if (found[c] != names[c]) {
          p.add(at(k) + "column " + std::to_string(c + 1) + ": expected '" + names[c] +
                "', found " + quote(found[c]));
          break;
        }
      }
    }
    p.raise_if_any();  // without the right columns the numbers mean nothing
  }
  ++k;

  // Data lines.
  std::size_t last = lines.size();
  while (last > k && trim(lines[last - 1]).empty()) --last;  // trailing blank lines
  t.origin.first_data_line = static_cast<int>(k + 1);
  const std::size_t rows = last - k;
  const std::size_t m = rows > kMaxSamples ? kMaxSamples : rows;
  t.time_s.reserve(m);
  for (auto* v : {&t.reference_rad, &t.feedforward_Nm, &t.r_q_rad, &t.tau_nl_Nm}) v->reserve(m * n);
  std::vector<double> row(ncol);
  for (std::size_t j = 0; j < rows; ++j) {
    const std::string_view l = lines[k + j];
    const std::string w = at(k + j) + "sample " + std::to_string(j);
    std::size_t fields = 0;
    bool bad = false;
    if (trim(l).empty()) {
      p.add(w + ": expected " + std::to_string(ncol) + " numbers, found a blank line");
      bad = true;
    } else {
      for (std::size_t pos = 0;;) {
        const std::size_t c = l.find(',', pos);
        const std::string_view f = trim(l.substr(pos, c == std::string_view::npos ? c : c - pos));
        if (fields < ncol) {
          double v = 0;
          if (!parse_double(f, v)) {
            p.add(w + ", column " + names[fields] + ": expected a number, found " + quote(f));
            bad = true;
          } else if (!std::isfinite(v)) {
            p.add(w + ", column " + names[fields] + ": expected a finite number, found " +
                  quote(f));
            bad = true;
          }
          row[fields] = v;
        }
        ++fields;
        if (c == std::string_view::npos) break;
        pos = c + 1;
      }
      if (fields != ncol) {
        p.add(w + ": expected " + std::to_string(ncol) + " numbers, found " +
              std::to_string(fields));
        bad = true;
      }
    }
    if (bad) std::fill(row.begin(), row.end(), 0.0);
    if (!bad && !time_on_grid(row[0], j, t.header.sample_period_s) && key_ok[kPeriod]) {
      p.add(w + ", column t_s: expected j*T = " +
            num(static_cast<double>(j) * t.header.sample_period_s) +
            " s (the grid of sample_period_s " + num(t.header.sample_period_s) +
            " s, from 0), found " + num(row[0]));
    }
    t.time_s.push_back(row[0]);
    for (std::size_t i = 0; i < n; ++i) {
      t.reference_rad.push_back(row[1 + i]);
      t.feedforward_Nm.push_back(row[1 + n + i]);
      t.r_q_rad.push_back(row[1 + 2 * n + i]);
      t.tau_nl_Nm.push_back(row[1 + 3 * n + i]);
    }
  }
  if (key_ok[kSamples] && rows != t.header.samples) {
    p.add(where(source, key_line[kSamples]) + "samples: expected " +
          std::to_string(t.header.samples) + " data lines (the header's count), found " +
          std::to_string(rows));
  }
  if (rows == 0 && !key_ok[kSamples])
    p.add(at(k > 0 ? k - 1 : 0) + "expected at least one data line, found none");
  p.raise_if_any();
  return t;
}

Tables read_tables(const std::string& path) {
  std::string text;
  try {
    text = io::read_file(path, io::kMaxDataFile, "tables file");
  } catch (const io::ReadError& e) {
    throw TablesError({e.what()});
  }
  return parse_tables(text, path);
}

void check_tables(const Tables& t, const config::RobotConfig& cfg) {
  Problems p;
  check_shape(t, p);
  p.raise_if_any();
  check_values(t, p);

  const TablesHeader& h = t.header;
  const std::string& src = t.origin.source;
  const std::string cfg_name = cfg.source.empty()
                                   ? std::string("the configuration")
                                   : std::filesystem::path(cfg.source).filename().string();
  if (h.robot != cfg.robot) {
    p.add(where(src, t.origin.robot_line) + "robot: expected '" + cfg.robot + "' (robot of " +
          cfg_name + "), found '" + h.robot + "'");
  }
  const double period_cfg = static_cast<double>(cfg.control_period_us) * 1e-6;
  if (!(std::fabs(h.sample_period_s - period_cfg) <= 1e-9 * period_cfg)) {
    p.add(where(src, t.origin.period_line) + "sample_period_s: expected " + lim(period_cfg) +
          " s (control_period_us " + std::to_string(cfg.control_period_us) + " of " + cfg_name +
          "), found " + num(h.sample_period_s));
  }
  if (h.joints != cfg.joints.size()) {
    p.add(where(src, t.origin.joints_line) + "joints: expected " +
          std::to_string(cfg.joints.size()) + " (joints of " + cfg_name + "), found " +
          std::to_string(h.joints));
    p.raise_if_any();  // the limits cannot be matched to columns
  }

  const std::size_t n = h.joints;
  const auto line_of = [&](std::size_t j) {
    return t.origin.first_data_line > 0 ? t.origin.first_data_line + static_cast<int>(j) : 0;
  };
  for (std::size_t i = 0; i < n; ++i) {
    const config::JointConfig& jc = cfg.joints[i];
    const double N = jc.gear_ratio;
    const double lo = std::fmin(jc.limits.position_min_rad * N, jc.limits.position_max_rad * N);
    const double hi = std::fmax(jc.limits.position_min_rad * N, jc.limits.position_max_rad * N);
    const double tmax = jc.limits.torque_Nm;
    const std::string id = std::to_string(i + 1);
    for (std::size_t j = 0; j < h.samples; ++j) {
      const double q = t.reference_rad[j * n + i];
      const double tau = t.feedforward_Nm[j * n + i];
      if (std::isfinite(q) && (q < lo || q > hi)) {
        p.add(where(src, line_of(j)) + "sample " + std::to_string(j) + ", joint '" + jc.name +
              "' (qref_rad_" + id + "): expected a motor-side reference within [" + lim(lo) + ", " +
              lim(hi) + "] rad (load-side position_rad [" + num(jc.limits.position_min_rad) + ", " +
              num(jc.limits.position_max_rad) + "] x gear ratio " + num(N) + "), found " + num(q));
      }
      if (std::isfinite(tau) && std::fabs(tau) > tmax) {
        p.add(where(src, line_of(j)) + "sample " + std::to_string(j) + ", joint '" + jc.name +
              "' (tauff_Nm_" + id + "): expected a feedforward torque within +-" + num(tmax) +
              " Nm (torque_Nm of the joint), found " + num(tau));
      }
      // The learned columns are not played, but the next learn step starts from them: a value
      // no table could need is a damaged file (1e300 passed ilcan-rt and would pass to T_k+2).
      const double rq = t.r_q_rad[j * n + i];
      const double taunl = t.tau_nl_Nm[j * n + i];
      if (std::isfinite(rq) && std::fabs(rq) > hi - lo) {
        p.add(where(src, line_of(j)) + "sample " + std::to_string(j) + ", joint '" + jc.name +
              "' (rq_rad_" + id + "): expected a reference update within +-" + lim(hi - lo) +
              " rad (the joint's motor-side position range), found " + num(rq));
      }
      if (std::isfinite(taunl) && std::fabs(taunl) > kMaxTorqueUpdate * tmax) {
        p.add(where(src, line_of(j)) + "sample " + std::to_string(j) + ", joint '" + jc.name +
              "' (taunl_Nm_" + id + "): expected a torque update within +-" +
              num(kMaxTorqueUpdate * tmax) + " Nm (twice torque_Nm of the joint), found " +
              num(taunl));
      }
    }
  }
  p.raise_if_any();
}

Tables load_tables(const std::string& path, const config::RobotConfig& cfg) {
  Tables t = read_tables(path);
  check_tables(t, cfg);
  return t;
}

// ---- atomic writer ------------------------------------------------------------------------

namespace {

void put(std::string& s, double v) {
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof buf, v, std::chars_format::general);
  s.append(buf, r.ptr);
}

}  // namespace

void write_tables(const std::string& path, const Tables& t, const TablesWriteHook& hook) {
  {
    Problems p;
    check_shape(t, p);
    p.raise_if_any();
    check_values(t, p);
    p.raise_if_any();
  }
  {
    const std::string base = std::filesystem::path(path).filename().string();
    if (base.empty() || base == "." || base == "..")
      throw TablesError({"write_tables: expected a file path, found '" + path + "'"});
  }
  io::AtomicFile file(path);
  std::string b;
  const auto flush = [&] {
    file.write(b);
    b.clear();
  };
  const TablesHeader& h = t.header;
  b += kMagic;
  b += "\n# format_version: " + std::to_string(kTablesFormatVersion);
  b += "\n# robot: " + h.robot;
  b += "\n# trajectory: " + h.trajectory;
  b += "\n# sample_period_s: " + num(h.sample_period_s);
  b += "\n# joints: " + std::to_string(h.joints);
  b += "\n# iteration: " + std::to_string(h.iteration);
  b += "\n# samples: " + std::to_string(h.samples);
  if (!h.learn_state.empty()) b += "\n# learn_state: " + h.learn_state;
  b += '\n';
  b += tables_column_line(h.joints);
  b += '\n';
  const std::size_t n = h.joints;
  constexpr std::size_t kChunk = 1 << 16;
  for (std::size_t j = 0; j < h.samples; ++j) {
    put(b, t.time_s[j]);
    for (const auto* col : {&t.reference_rad, &t.feedforward_Nm, &t.r_q_rad, &t.tau_nl_Nm}) {
      for (std::size_t i = 0; i < n; ++i) {
        b += ',';
        put(b, (*col)[j * n + i]);
      }
    }
    b += '\n';
    if (hook) {
      flush();
      hook(file.temp_path(), j + 1);
    } else if (b.size() >= kChunk) {
      flush();
    }
  }
  flush();
  file.commit();
}

}  // namespace ilcan::control
