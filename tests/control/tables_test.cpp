// The tables file: exact round trip, a clear error for every kind of bad input (file:line,
// expected, found), checks against the robot configuration, and the atomic writer (a failure or
// a SIGKILL mid-write never damages the file it replaces).
#include "ilcan/control/tables.hpp"

#include <dirent.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <limits>
#include <random>
#include <sstream>
#include <stdexcept>
#include <string>
#include <system_error>
#include <cerrno>
#include <thread>
#include <vector>

#include "ilcan/config/robot_config.hpp"
#include "test_options.hpp"

using namespace ilcan;
using control::Tables;
using control::TablesError;
using control::TablesHeader;

namespace {

const config::RobotConfig& default_config() {
  static const config::RobotConfig cfg =
      config::load_robot_config(std::string(ILCAN_SOURCE_DIR) + "/config/default.yaml");
  return cfg;
}

//! A fresh directory under the test temp dir, removed at the end of the test.
class TempDir {
 public:
  TempDir() {
    std::string tmpl = ::testing::TempDir() + "ilcan_tables_XXXXXX";
    if (::mkdtemp(tmpl.data()) == nullptr) throw std::runtime_error("mkdtemp failed");
    path_ = tmpl;
  }
  ~TempDir() { std::filesystem::remove_all(path_); }
  [[nodiscard]] const std::string& path() const { return path_; }
  [[nodiscard]] std::string file(const std::string& name) const { return path_ + "/" + name; }
  //! Names in the directory, sorted.
  [[nodiscard]] std::vector<std::string> entries() const {
    std::vector<std::string> v;
    for (const auto& e : std::filesystem::directory_iterator(path_))
      v.push_back(e.path().filename().string());
    std::sort(v.begin(), v.end());
    return v;
  }

 private:
  std::string path_;
};

std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

//! Random tables that fit the default configuration: each value uses the full double range of
//! digits, references within 90 % of the motor-side limits, feedforward within 90 % of the
//! torque limit.
Tables random_tables(std::uint64_t seed, std::size_t samples = 200, std::uint32_t iteration = 3) {
  const auto& cfg = default_config();
  TablesHeader h;
  h.robot = cfg.robot;
  h.trajectory = "square";
  h.sample_period_s = cfg.control_period_us * 1e-6;
  h.joints = cfg.joints.size();
  h.iteration = iteration;
  h.samples = samples;
  Tables t = Tables::zeros(h);
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> U(-0.9, 0.9);
  for (std::size_t j = 0; j < samples; ++j) {
    for (std::size_t i = 0; i < h.joints; ++i) {
      const auto& jc = cfg.joints[i];
      const double mid = 0.5 * (jc.limits.position_min_rad + jc.limits.position_max_rad);
      const double half = 0.5 * (jc.limits.position_max_rad - jc.limits.position_min_rad);
      t.reference_rad[t.at(j, i)] = (mid + U(rng) * half) * jc.gear_ratio;
      t.feedforward_Nm[t.at(j, i)] = U(rng) * jc.limits.torque_Nm;
      t.r_q_rad[t.at(j, i)] = U(rng) * 1e-3;
      t.tau_nl_Nm[t.at(j, i)] = U(rng) * 1e-7;
    }
  }
  return t;
}

void expect_same(const Tables& a, const Tables& b) {
  EXPECT_EQ(a.header.format_version, b.header.format_version);
  EXPECT_EQ(a.header.robot, b.header.robot);
  EXPECT_EQ(a.header.trajectory, b.header.trajectory);
  EXPECT_EQ(a.header.sample_period_s, b.header.sample_period_s);
  EXPECT_EQ(a.header.joints, b.header.joints);
  EXPECT_EQ(a.header.iteration, b.header.iteration);
  EXPECT_EQ(a.header.samples, b.header.samples);
  EXPECT_EQ(a.time_s, b.time_s);  // bit for bit
  EXPECT_EQ(a.reference_rad, b.reference_rad);
  EXPECT_EQ(a.feedforward_Nm, b.feedforward_Nm);
  EXPECT_EQ(a.r_q_rad, b.r_q_rad);
  EXPECT_EQ(a.tau_nl_Nm, b.tau_nl_Nm);
}

//! The text of a small valid file for the default configuration (2 samples), to corrupt.
std::string good_text(std::size_t samples = 2) {
  std::string s =
      "# ilcan tables\n"
      "# format_version: 1\n"
      "# robot: fanuc-m16ib20\n"
      "# trajectory: square\n"
      "# sample_period_s: 0.001\n"
      "# joints: 6\n"
      "# iteration: 0\n"
      "# samples: " +
      std::to_string(samples) + "\n" + control::tables_column_line(6) + "\n";
  for (std::size_t j = 0; j < samples; ++j) {
    std::ostringstream row;
    row.precision(17);
    row << static_cast<double>(j) * 1e-3;
    for (int c = 0; c < 24; ++c) row << ",0.5";
    s += row.str() + "\n";
  }
  return s;
}

//! The problems of parsing (and, with a configuration, checking) text; "" when it passes.
std::string problems_of(const std::string& text, bool check = false) {
  try {
    const Tables t = control::parse_tables(text, "t.csv");
    if (check) control::check_tables(t, default_config());
  } catch (const TablesError& e) {
    return e.what();
  }
  return "";
}

// Replaces the first occurrence of `from` in the text.
std::string with(std::string text, const std::string& from, const std::string& to) {
  const auto p = text.find(from);
  if (p == std::string::npos) throw std::logic_error("fixture: '" + from + "' not in the text");
  return text.replace(p, from.size(), to);
}

#define EXPECT_PROBLEM(text_, needle_)                                    \
  do {                                                                    \
    const std::string m_ = (text_);                                       \
    EXPECT_NE(m_.find(needle_), std::string::npos) << "message:\n" << m_; \
  } while (0)

TEST(Tables, RoundTripIsExactOverSeededTables) {
  TempDir dir;
  const std::string path = dir.file("tables_3.csv");
  const std::uint64_t cases = std::min<std::uint64_t>(ilcan::test::count() / 50 + 1, 50);
  for (std::uint64_t c = 0; c < cases; ++c) {
    const Tables t = random_tables(ilcan::test::seed() + c, 100 + c, static_cast<std::uint32_t>(c));
    control::write_tables(path, t);
    const Tables r = control::load_tables(path, default_config());
    expect_same(t, r);
    EXPECT_EQ(r.origin.source, path);
    EXPECT_EQ(r.origin.robot_line, 3);
    EXPECT_EQ(r.origin.first_data_line, 10);
  }
  EXPECT_EQ(dir.entries(), std::vector<std::string>{"tables_3.csv"});  // no temporary left
}

TEST(Tables, FileLooksAsDocumented) {
  TempDir dir;
  Tables t = random_tables(1, 3, 7);
  t.reference_rad[t.at(1, 0)] = 0.1;
  t.feedforward_Nm[t.at(1, 0)] = -2.5;
  control::write_tables(dir.file("t.csv"), t);
  const std::string text = slurp(dir.file("t.csv"));
  EXPECT_EQ(
      text.rfind("# ilcan tables\n# format_version: 1\n# robot: fanuc-m16ib20\n"
                 "# trajectory: square\n# sample_period_s: 0.001\n# joints: 6\n# iteration: 7\n"
                 "# samples: 3\nt_s,qref_rad_1,qref_rad_2,qref_rad_3,qref_rad_4,qref_rad_5,"
                 "qref_rad_6,tauff_Nm_1,",
                 0),
      0U)
      << text;
  EXPECT_NE(text.find("\n0.001,0.1,"), std::string::npos);
  EXPECT_NE(text.find(",taunl_Nm_6\n0,"), std::string::npos);
  // The player sees the two played columns.
  const auto v = t.view();
  EXPECT_EQ(v.reference(1)[0], 0.1);
  EXPECT_EQ(v.feedforward(1)[0], -2.5);
}

TEST(Tables, ReaderAcceptsCommentsCrlfSpacesAndTrailingBlankLines) {
  std::string text = good_text(3);
  text = with(text, "# joints: 6\n", "## a free comment\n#   joints :  6  \n");
  std::string crlf;
  for (const char c : text) {
    if (c == '\n') crlf += '\r';
    crlf += c;
  }
  crlf = with(crlf, "0.001,0.5,", "0.001 , 0.5,");
  crlf += "\n\n";
  EXPECT_EQ(problems_of(crlf, true), "");
  const Tables t = control::parse_tables(crlf, "x");
  EXPECT_EQ(t.header.joints, 6U);
  EXPECT_EQ(t.header.samples, 3U);
  EXPECT_EQ(t.origin.joints_line, 7);
}

TEST(Tables, HeaderProblemsNameTheLineAndWhatWasExpected) {
  const std::string g = good_text();
  EXPECT_EQ(problems_of(g, true), "");
  EXPECT_PROBLEM(problems_of(""),
                 "t.csv:1: expected the first line '# ilcan tables', found an empty file");
  EXPECT_PROBLEM(problems_of(with(g, "# ilcan tables", "time,q1")),
                 "t.csv:1: expected the first line '# ilcan tables', found 'time,q1'");
  EXPECT_PROBLEM(problems_of(with(g, "# format_version: 1", "# format_version: 2")),
                 "t.csv:2: format_version: expected 1, found '2'");
  EXPECT_PROBLEM(problems_of(with(g, "# trajectory: square", "# trajectroy: square")),
                 "t.csv:4: unknown header key 'trajectroy'");
  EXPECT_PROBLEM(problems_of(with(g, "# trajectory: square", "# trajectroy: square")),
                 "missing header key 'trajectory'");
  EXPECT_PROBLEM(problems_of(with(g, "# iteration: 0\n", "# iteration: 0\n# robot: x\n")),
                 "t.csv:8: duplicate header key 'robot' (first on line 3)");
  EXPECT_PROBLEM(
      problems_of(with(g, "# robot: fanuc-m16ib20", "# robot fanuc")),
      "t.csv:3: expected a header line '# key: value' (or a '##' comment), found '# robot fanuc'");
  EXPECT_PROBLEM(problems_of(with(g, "0.001\n", "-0.001\n")),
                 "sample_period_s: expected a finite period > 0 s, found '-0.001'");
  EXPECT_PROBLEM(problems_of(with(g, "sample_period_s: 0.001", "sample_period_s: nan")),
                 "t.csv:5: sample_period_s: expected a finite period > 0 s, found 'nan'");
  EXPECT_PROBLEM(problems_of(with(g, "# joints: 6", "# joints: six")),
                 "t.csv:6: joints: expected a joint count 1..64, found 'six'");
  EXPECT_PROBLEM(problems_of(with(g, "# iteration: 0", "# iteration: -1")),
                 "t.csv:7: iteration: expected an iteration 0..4294967295, found '-1'");
  EXPECT_PROBLEM(problems_of(with(g, "# samples: 2", "# samples: 0")),
                 "t.csv:8: samples: expected a sample count 1..100000000, found '0'");
  EXPECT_PROBLEM(problems_of(with(g, "# robot: fanuc-m16ib20", "# robot:")),
                 "t.csv:3: robot: expected a name, found nothing");
  // The header ends without a column line.
  EXPECT_PROBLEM(problems_of(g.substr(0, g.find("t_s,"))),
                 "expected the column line, found the end of the file");
}

TEST(Tables, ColumnLineMustNameEveryColumn) {
  const std::string g = good_text();
  EXPECT_PROBLEM(problems_of(with(g, "qref_rad_2,", "q2,")),
                 "t.csv:9: column 3: expected 'qref_rad_2', found 'q2'");
  EXPECT_PROBLEM(problems_of(with(g, ",taunl_Nm_6", "")),
                 "t.csv:9: expected the column line of 6 joints (25 columns: t_s,qref_rad_1,...,"
                 "taunl_Nm_6), found 24 columns");
  EXPECT_PROBLEM(problems_of(with(g, "# joints: 6", "# joints: 5")),
                 "column line of 5 joints (21 columns");
}

TEST(Tables, DataProblemsNameLineSampleAndColumn) {
  const std::string g = good_text(3);
  // Line 10 is sample 0, 11 sample 1, 12 sample 2.
  EXPECT_PROBLEM(problems_of(with(g, "0.001,0.5,", "0.001,nan,")),
                 "t.csv:11: sample 1, column qref_rad_1: expected a finite number, found 'nan'");
  EXPECT_PROBLEM(problems_of(with(g, "0.002,0.5,0.5,0.5,0.5,0.5,0.5,0.5",
                                  "0.002,0.5,0.5,0.5,0.5,0.5,0.5,-inf")),
                 "t.csv:12: sample 2, column tauff_Nm_1: expected a finite number, found '-inf'");
  EXPECT_PROBLEM(problems_of(with(g, "0.001,0.5,", "0.001,1.5x,")),
                 "t.csv:11: sample 1, column qref_rad_1: expected a number, found '1.5x'");
  EXPECT_PROBLEM(problems_of(with(g, "0.001,0.5,", "0.001,,")),
                 "t.csv:11: sample 1, column qref_rad_1: expected a number, found ''");
  EXPECT_PROBLEM(problems_of(with(g, "0.001,0.5,", "0.001,")),
                 "t.csv:11: sample 1: expected 25 numbers, found 24");
  EXPECT_PROBLEM(problems_of(with(g, "0.001,0.5,", "0.001,0.5,0.5,")),
                 "t.csv:11: sample 1: expected 25 numbers, found 26");
  EXPECT_PROBLEM(problems_of(with(g, "0.002,", "\n0.002,")),
                 "t.csv:12: sample 2: expected 25 numbers, found a blank line");
  EXPECT_PROBLEM(problems_of(with(g, "# samples: 3", "# samples: 4")),
                 "t.csv:8: samples: expected 4 data lines (the header's count), found 3");
  EXPECT_PROBLEM(problems_of(with(g, "# samples: 3", "# samples: 2")),
                 "t.csv:8: samples: expected 2 data lines (the header's count), found 3");
  EXPECT_PROBLEM(problems_of(g.substr(0, g.find("\n0,") + 1)),
                 "samples: expected 3 data lines (the header's count), found 0");
}

TEST(Tables, TimeColumnMustAdvanceByThePeriodFromZero) {
  const std::string g = good_text(3);
  EXPECT_PROBLEM(problems_of(with(g, "\n0,", "\n0.0005,")),
                 "t.csv:10: sample 0, column t_s: expected j*T = 0 s (the grid of "
                 "sample_period_s 0.001 s, from 0), found 0.0005");
  EXPECT_PROBLEM(problems_of(with(g, "0.002,", "0.001,")),  // repeated time: not monotonic
                 "t.csv:12: sample 2, column t_s: expected j*T = 0.002 s");
  EXPECT_PROBLEM(problems_of(with(g, "0.002,", "0.0021,")), "found 0.0021");
  EXPECT_EQ(problems_of(with(g, "0.002,", "0.0020000000001,")), "");  // within 1e-6 T
}

TEST(Tables, HeaderMustMatchTheRobotConfiguration) {
  const std::string g = good_text();
  EXPECT_PROBLEM(problems_of(with(g, "robot: fanuc-m16ib20", "robot: kuka"), true),
                 "t.csv:3: robot: expected 'fanuc-m16ib20' (robot of default.yaml), found 'kuka'");
  EXPECT_PROBLEM(problems_of(with(with(g, "sample_period_s: 0.001", "sample_period_s: 0.002"),
                                  "\n0.001,", "\n0.002,"),
                             true),
                 "t.csv:5: sample_period_s: expected 0.001 s (control_period_us 1000 of "
                 "default.yaml), found 0.002");
  // A 5-joint file read on its own is fine; against the 6-joint robot it is refused.
  std::string five = with(g, "# joints: 6", "# joints: 5");
  five = with(five, control::tables_column_line(6), control::tables_column_line(5));
  five = with(five, "0,0.5,0.5,0.5,0.5,", "0,");
  five = with(five, "0.001,0.5,0.5,0.5,0.5,", "0.001,");
  EXPECT_EQ(problems_of(five), "");
  EXPECT_PROBLEM(problems_of(five, true),
                 "t.csv:6: joints: expected 6 (joints of default.yaml), found 5");
}

TEST(Tables, ReferencesMustStayWithinTheMotorSidePositionLimits) {
  const auto& cfg = default_config();
  Tables t = random_tables(5, 10);
  t.origin.source = "mem.csv";
  t.origin.first_data_line = 10;
  EXPECT_NO_THROW(control::check_tables(t, cfg));
  // j1: position_rad [-2.9671, 2.9671] x gear ratio 120: 300 rad is inside on the motor side,
  // though far outside the load-side numbers.
  t.reference_rad[t.at(4, 0)] = 300.0;
  EXPECT_NO_THROW(control::check_tables(t, cfg));
  t.reference_rad[t.at(4, 0)] = 2.9671 * 120 + 1e-9;
  try {
    control::check_tables(t, cfg);
    FAIL();
  } catch (const TablesError& e) {
    EXPECT_PROBLEM(std::string(e.what()),
                   "mem.csv:14: sample 4, joint 'j1' (qref_rad_1): expected a motor-side "
                   "reference within [-356.052, 356.052] rad (load-side position_rad [-2.9671, "
                   "2.9671] x gear ratio 120), found 356.052000000");
    EXPECT_EQ(e.problems().size(), 1U);
  }
  t.reference_rad[t.at(4, 0)] = 0;
  // j3: [-2.9671, 5.0615] x 100: asymmetric.
  t.reference_rad[t.at(7, 2)] = -300;
  try {
    control::check_tables(t, cfg);
    FAIL();
  } catch (const TablesError& e) {
    EXPECT_PROBLEM(std::string(e.what()), "mem.csv:17: sample 7, joint 'j3' (qref_rad_3)");
    EXPECT_PROBLEM(std::string(e.what()), "within [-296.71, 506.15] rad");
  }
}

TEST(Tables, FeedforwardMustStayWithinTheTorqueLimit) {
  Tables t = random_tables(6, 10);
  t.feedforward_Nm[t.at(2, 5)] = -1.5;  // j6 torque limit 1.5 Nm: inclusive
  EXPECT_NO_THROW(control::check_tables(t, default_config()));
  t.feedforward_Nm[t.at(2, 5)] = -1.5000001;
  try {
    control::check_tables(t, default_config());
    FAIL();
  } catch (const TablesError& e) {
    EXPECT_PROBLEM(std::string(e.what()),
                   "tables: sample 2, joint 'j6' (tauff_Nm_6): expected a feedforward torque "
                   "within +-1.5 Nm (torque_Nm of the joint), found -1.5000001");
  }
}

// Issue 15, item 11: 1e300 in the learned columns passed ilcan-rt (they are not played, but
// the next learn step starts from them).
TEST(Tables, LearnedColumnsMustStayWithinSanityBounds) {
  Tables t = random_tables(6, 10);
  EXPECT_NO_THROW(control::check_tables(t, default_config()));
  t.tau_nl_Nm[t.at(3, 5)] = 3.0;  // j6 torque limit 1.5 Nm: twice it is inclusive
  EXPECT_NO_THROW(control::check_tables(t, default_config()));
  t.tau_nl_Nm[t.at(3, 5)] = 1e300;
  t.r_q_rad[t.at(4, 0)] = -1e300;
  try {
    control::check_tables(t, default_config());
    FAIL();
  } catch (const TablesError& e) {
    EXPECT_PROBLEM(std::string(e.what()),
                   "tables: sample 3, joint 'j6' (taunl_Nm_6): expected a torque update within "
                   "+-3 Nm (twice torque_Nm of the joint), found 1e+300");
    EXPECT_PROBLEM(std::string(e.what()), "tables: sample 4, joint 'j1' (rq_rad_1): expected a "
                                          "reference update within +-");
  }
}

TEST(Tables, LoadNamesTheFileAndLineOfALimitViolation) {
  TempDir dir;
  Tables t = random_tables(8, 20);
  t.feedforward_Nm[t.at(11, 1)] = 40;             // j2 limit 36 Nm
  control::write_tables(dir.file("bad.csv"), t);  // the writer knows no robot: accepts it
  try {
    (void)control::load_tables(dir.file("bad.csv"), default_config());
    FAIL();
  } catch (const TablesError& e) {
    EXPECT_PROBLEM(std::string(e.what()),
                   dir.file("bad.csv") + ":21: sample 11, joint 'j2' (tauff_Nm_2)");
  }
}

TEST(Tables, ManyProblemsAreListedUpToTheCapThenCounted) {
  Tables t = random_tables(9, 100);
  for (double& v : t.r_q_rad) v = std::numeric_limits<double>::quiet_NaN();
  try {
    control::check_tables(t, default_config());
    FAIL();
  } catch (const TablesError& e) {
    ASSERT_EQ(e.problems().size(), control::kTablesMaxProblems + 1);
    EXPECT_EQ(e.problems().back(), "... and 580 more problem(s)");
    EXPECT_PROBLEM(e.problems().front(),
                   "sample 0, column rq_rad_1: expected a finite number, found nan");
  }
}

TEST(Tables, InconsistentTablesAreRefusedAndNothingIsWritten) {
  TempDir dir;
  Tables t = random_tables(10, 10);
  t.reference_rad.pop_back();
  try {
    control::write_tables(dir.file("t.csv"), t);
    FAIL();
  } catch (const TablesError& e) {
    EXPECT_PROBLEM(std::string(e.what()),
                   "column reference_rad: expected 60 values (10 samples x 6), found 59");
  }
  t = random_tables(10, 10);
  t.tau_nl_Nm[3] = std::numeric_limits<double>::infinity();
  EXPECT_THROW(control::write_tables(dir.file("t.csv"), t), TablesError);
  t = random_tables(10, 10);
  t.time_s[4] += 1e-4;
  EXPECT_THROW(control::write_tables(dir.file("t.csv"), t), TablesError);
  t = random_tables(10, 10);
  t.header.robot = "two\nlines";
  EXPECT_THROW(control::write_tables(dir.file("t.csv"), t), TablesError);
  EXPECT_TRUE(dir.entries().empty());
  // Tables::zeros refuses a header it could not write.
  TablesHeader h = t.header;
  h.joints = 0;
  EXPECT_THROW((void)Tables::zeros(h), TablesError);
}

TEST(Tables, UnreadableFileOrMissingDirectoryIsAClearError) {
  try {
    (void)control::read_tables("/nonexistent/tables.csv");
    FAIL();
  } catch (const TablesError& e) {
    EXPECT_PROBLEM(std::string(e.what()), "/nonexistent/tables.csv: cannot open the tables file");
  }
  try {
    control::write_tables("/nonexistent/dir/tables.csv", random_tables(1, 2));
    FAIL();
  } catch (const std::system_error& e) {  // a failed write, not refused tables (TablesError)
    EXPECT_EQ(e.code().value(), ENOENT);
    EXPECT_PROBLEM(std::string(e.what()),
                   "writing '/nonexistent/dir/tables.csv': creating a temporary file in "
                   "'/nonexistent/dir' failed");
    EXPECT_PROBLEM(std::string(e.what()), "No such file or directory");
  }
}

// ---- atomicity ----------------------------------------------------------------------------

TEST(TablesAtomicWrite, TemporaryIsNextToTheTargetWhichStaysUnchangedUntilRename) {
  TempDir dir;
  const std::string path = dir.file("tables.csv");
  control::write_tables(path, random_tables(1, 50));
  const std::string old_text = slurp(path);
  const Tables next = random_tables(2, 50);
  std::size_t calls = 0;
  std::string temp;
  control::write_tables(path, next, [&](const std::string& temp_path, std::size_t rows) {
    ++calls;
    EXPECT_EQ(rows, calls);
    temp = temp_path;
    // Unnamed (O_TMPFILE, opened by /proc/self/fd/N) or named beside the target.
    if (temp_path.rfind("/proc/self/fd/", 0) != 0) {
      EXPECT_EQ(std::filesystem::path(temp_path).parent_path(), std::filesystem::path(dir.path()));
      EXPECT_EQ(std::filesystem::path(temp_path).filename().string().rfind(".tables.csv.tmp.", 0),
                0U);
    } else {
      EXPECT_EQ(dir.entries(), std::vector<std::string>{"tables.csv"}) << "a named temporary";
    }
    EXPECT_TRUE(std::filesystem::exists(temp_path));
    EXPECT_EQ(slurp(path), old_text) << "target changed before the rename, row " << rows;
    // What is in the temporary so far is exactly what was handed over: the header and `rows`
    // data lines.
    const std::string partial = slurp(temp_path);
    EXPECT_EQ(static_cast<std::size_t>(std::count(partial.begin(), partial.end(), '\n')), 9 + rows);
  });
  EXPECT_EQ(calls, 50U);
  EXPECT_FALSE(std::filesystem::exists(temp));
  expect_same(control::load_tables(path, default_config()), next);
  EXPECT_EQ(dir.entries(), std::vector<std::string>{"tables.csv"});
}

TEST(TablesAtomicWrite, FailureMidWayLeavesTheOldFileAndNoTemporary) {
  TempDir dir;
  const std::string path = dir.file("tables.csv");
  control::write_tables(path, random_tables(1, 50));
  const std::string old_text = slurp(path);
  EXPECT_THROW(control::write_tables(path, random_tables(2, 50),
                                     [](const std::string&, std::size_t rows) {
                                       if (rows == 20) throw std::runtime_error("disk full");
                                     }),
               std::runtime_error);
  EXPECT_EQ(slurp(path), old_text);
  EXPECT_EQ(dir.entries(), std::vector<std::string>{"tables.csv"});
}

TEST(TablesAtomicWrite, ReplacedFileKeepsItsPermissions) {
  TempDir dir;
  const std::string path = dir.file("tables.csv");
  control::write_tables(path, random_tables(1, 5));
  ASSERT_EQ(::chmod(path.c_str(), 0640), 0);
  control::write_tables(path, random_tables(2, 5));
  struct stat st {};
  ASSERT_EQ(::stat(path.c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 07777, 0640U);
}

// A child process killed with SIGKILL in the middle of writing: the old file is intact.
TEST(TablesAtomicWrite, ProcessKilledMidWriteLeavesTheOldFileIntact) {
  TempDir dir;
  const std::string path = dir.file("tables.csv");
  const Tables old_tables = random_tables(1, 2000);
  control::write_tables(path, old_tables);
  const std::string old_text = slurp(path);
  const Tables next = random_tables(2, 2000);

  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    try {
      control::write_tables(path, next, [](const std::string&, std::size_t rows) {
        if (rows == 1000) ::raise(SIGKILL);
      });
    } catch (...) {
    }
    ::_exit(3);  // not reached: the kill comes first
  }
  int status = 0;
  ASSERT_EQ(::waitpid(child, &status, 0), child);
  ASSERT_TRUE(WIFSIGNALED(status));
  EXPECT_EQ(WTERMSIG(status), SIGKILL);
  EXPECT_EQ(slurp(path), old_text);
  expect_same(control::load_tables(path, default_config()), old_tables);
  // The killed writer's temporary had no name (O_TMPFILE): nothing is left beside the target
  // (issue 15, item 4: the named temporary of the old writer stayed after such a kill).
  EXPECT_EQ(dir.entries(), std::vector<std::string>{"tables.csv"});
}

// Killed at a random moment (possibly during fsync or rename): the target is always one whole
// file, old or new, never a mixture or a truncation.
TEST(TablesAtomicWrite, RandomlyTimedKillsLeaveEitherTheOldOrTheNewFile) {
  TempDir dir;
  const std::string path = dir.file("tables.csv");
  const Tables a = random_tables(1, 3000);
  const Tables b = random_tables(2, 3000);
  control::write_tables(path, a);
  const std::string text_a = slurp(path);
  const auto t0 = std::chrono::steady_clock::now();
  control::write_tables(dir.file("b.csv"), b);
  const auto write_us =
      std::chrono::duration_cast<std::chrono::microseconds>(std::chrono::steady_clock::now() - t0)
          .count();
  const std::string text_b = slurp(dir.file("b.csv"));
  std::filesystem::remove(dir.file("b.csv"));

  // Kill moments spread over the first few writes of the child (it alternates b, a, b, ...).
  std::mt19937_64 rng(ilcan::test::seed());
  std::uniform_int_distribution<long> delay_us(0, 3 * static_cast<long>(write_us) + 1000);
  int saw_old = 0;
  int saw_new = 0;
  for (int round = 0; round < 12; ++round) {
    const pid_t child = ::fork();
    ASSERT_GE(child, 0);
    if (child == 0) {
      for (int k = 0;; ++k) {
        try {
          control::write_tables(path, k % 2 == 0 ? b : a);
        } catch (...) {
          ::_exit(4);
        }
      }
    }
    std::this_thread::sleep_for(std::chrono::microseconds(delay_us(rng)));
    ::kill(child, SIGKILL);
    int status = 0;
    ASSERT_EQ(::waitpid(child, &status, 0), child);
    ASSERT_TRUE(WIFSIGNALED(status)) << "the writer failed instead of being killed";
    const std::string text = slurp(path);
    ASSERT_TRUE(text == text_a || text == text_b)
        << "round " << round << ": " << text.size() << " bytes, neither the old nor the new file";
    (text == text_a ? saw_old : saw_new) += 1;
  }
  EXPECT_EQ(saw_old + saw_new, 12);
  // Temporaries left: only a kill between linkat and rename (microseconds) can leave one.
  const std::size_t left = dir.entries().size() - 1;
  std::cout << "one write took " << write_us << " us; killed writers left the old file " << saw_old
            << " and the new file " << saw_new << " times, and " << left << " temporaries\n";
}

}  // namespace
