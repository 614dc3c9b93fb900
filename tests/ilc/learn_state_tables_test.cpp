// Tables T_k+1 and the learn state they continue from are one file (tables.hpp `learn_state`),
// written by one rename: no crash can leave new tables beside an old state (issue 15, item 4:
// with two files and two renames, 1 of 120 random kill -9s did, and learning on from that
// pair gave a different T_k+2). Also: the iteration counter does not wrap (item 11), and a key
// given twice in a learn state is an error (item 6).
#include <gtest/gtest.h>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>

#include "ilc_test_util.hpp"
#include "ilcan/control/tables.hpp"
#include "ilcan/ilc/feedforward.hpp"
#include "ilcan/ilc/learn.hpp"
#include "ilcan/ilc/learn_state.hpp"

namespace ilcan::ilc {
namespace {

model::JointTrajectory short_move() {
  model::JointVector amp;
  amp << 0.1, 0.1, 0.1, 0.2, 0.2, 0.2;
  return testing::out_and_back(testing::home(), amp, 0.3);
}

//! Measurements of a run that tracked with a small, smooth error on every joint.
Measurements measured(const model::JointTrajectory& traj) {
  const Eigen::Index n = traj.q().cols();
  Measurements m{traj.q(), traj.qd(), traj.qdd(), JointSeries(6, n), JointSeries(6, n),
                 JointSeries::Zero(6, n)};
  for (Eigen::Index c = 0; c < n; ++c) m.q_l.col(c).array() += 1e-4 * traj.qd().col(c).array();
  const NominalJoints joints = model::elastic_joints(testing::default_config());
  for (int i = 0; i < 6; ++i) {
    m.q_m.row(i) = m.q_l.row(i) * joints[static_cast<std::size_t>(i)].gear_ratio;
    m.qd_m.row(i) = m.qd_l.row(i) * joints[static_cast<std::size_t>(i)].gear_ratio;
  }
  return m;
}

struct TempDir {
  std::filesystem::path path = std::filesystem::temp_directory_path() /
                               ("ilcan_state_tables_" + std::to_string(::getpid()));
  TempDir() { std::filesystem::create_directories(path); }
  ~TempDir() { std::filesystem::remove_all(path); }
};

TEST(LearnStateInTables, TheNextTablesCarryTheStateAndReadBackExactly) {
  const config::RobotConfig& cfg = testing::default_config();
  const model::JointTrajectory traj = short_move();
  const JointSeries zero = JointSeries::Zero(6, traj.q().cols());
  const control::Tables t0 = make_tables(cfg, model::elastic_joints(cfg), traj, zero, zero, 0);
  EXPECT_FALSE(learn_state_of(t0).has_value());  // iteration 0: nothing learned yet

  const Setting s = Setting::kHybridLoad;
  const LearnResult r1 =
      learn_step(cfg, testing::m16ib20(), traj, t0, initial_learn_state(s), s, measured(traj));
  TempDir dir;
  const std::string path = (dir.path / "T1.csv").string();
  control::write_tables(path, r1.tables);
  // One file: no state file beside it, no temporary left.
  EXPECT_EQ(std::distance(std::filesystem::directory_iterator(dir.path), {}), 1);

  const control::Tables back = control::read_tables(path);
  const auto state = learn_state_of(back);
  ASSERT_TRUE(state.has_value());
  EXPECT_EQ(state->iteration, 1u);
  EXPECT_EQ(state->setting, s);
  for (std::size_t i = 0; i < 6; ++i) {
    const JointLearnState& a = state->joints[i];
    const JointLearnState& b = r1.state.joints[i];
    EXPECT_EQ(a.gamma_u, b.gamma_u);
    EXPECT_EQ(a.gamma_r, b.gamma_r);
    EXPECT_EQ(a.ep_norm2, b.ep_norm2);
    EXPECT_EQ(a.e0_inf, b.e0_inf);
    EXPECT_EQ(a.best_rms, b.best_rms);
    EXPECT_EQ(a.best_iteration, b.best_iteration);
  }
  // Learning on from the file equals learning on from memory.
  const Measurements m1 = measured(traj);
  const LearnResult from_file = learn_step(cfg, testing::m16ib20(), traj, back, *state, s, m1);
  const LearnResult from_memory =
      learn_step(cfg, testing::m16ib20(), traj, r1.tables, r1.state, s, m1);
  EXPECT_EQ(from_file.tables.r_q_rad, from_memory.tables.r_q_rad);
  EXPECT_EQ(from_file.tables.tau_nl_Nm, from_memory.tables.tau_nl_Nm);
  EXPECT_EQ(from_file.tables.header.learn_state, from_memory.tables.header.learn_state);
}

TEST(LearnStateInTables, AStateOfAnotherIterationIsRefusedWithItsLine) {
  control::Tables t = control::parse_tables(
      "# ilcan tables\n# format_version: 1\n# robot: r\n# trajectory: x\n"
      "# sample_period_s: 0.001\n# joints: 1\n# iteration: 3\n# samples: 1\n"
      "# learn_state: {format_version: 1, setting: \"RefILC(L)\", iteration: 2, joints: []}\n"
      "t_s,qref_rad_1,tauff_Nm_1,rq_rad_1,taunl_Nm_1\n0,0,0,0,0\n",
      "T3.csv");
  EXPECT_EQ(t.origin.learn_state_line, 9);
  try {
    (void)learn_state_of(t);
    FAIL() << "expected LearnStateError";
  } catch (const LearnStateError& e) {
    // The joint list is wrong too; the parse names the file and the line either way.
    EXPECT_NE(std::string(e.what()).find("T3.csv:9: learn_state"), std::string::npos) << e.what();
  }
  LearnState s = initial_learn_state(Setting::kRefIlcLoad);
  s.iteration = 2;
  t.header.learn_state = format_learn_state_line(s);
  try {
    (void)learn_state_of(t);
    FAIL() << "expected LearnStateError";
  } catch (const LearnStateError& e) {
    EXPECT_NE(std::string(e.what()).find("iteration 2, expected the tables' iteration 3"),
              std::string::npos)
        << e.what();
  }
  // A state line with a line break cannot be written into the header.
  t.header.learn_state = "{a: 1}\n# robot: other";
  EXPECT_THROW(control::write_tables("/nonexistent/never.csv", t), control::TablesError);
}

TEST(LearnStateInTables, TheIterationCounterDoesNotWrap) {
  const config::RobotConfig& cfg = testing::default_config();
  const model::JointTrajectory traj = short_move();
  const JointSeries zero = JointSeries::Zero(6, traj.q().cols());
  constexpr std::uint32_t kLast = std::numeric_limits<std::uint32_t>::max();
  const control::Tables t = make_tables(cfg, model::elastic_joints(cfg), traj, zero, zero, kLast);
  LearnState s = initial_learn_state(Setting::kHybridLoad);
  s.iteration = kLast;
  try {
    (void)learn_step(cfg, testing::m16ib20(), traj, t, s, Setting::kHybridLoad, measured(traj));
    FAIL() << "expected std::invalid_argument (iteration 2^32 - 1 would wrap to 0)";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("2^32 - 1"), std::string::npos) << e.what();
  }
}

TEST(LearnStateInTables, AKeyGivenTwiceIsAnError) {
  const std::string text = format_learn_state(initial_learn_state(Setting::kHybridLoad));
  EXPECT_NO_THROW((void)parse_learn_state(text, "s.yaml"));
  try {
    (void)parse_learn_state(text + "iteration: 7\n", "s.yaml");
    FAIL() << "expected LearnStateError: yaml-cpp would have taken the first 'iteration'";
  } catch (const LearnStateError& e) {
    EXPECT_NE(std::string(e.what()).find("key 'iteration' given twice"), std::string::npos)
        << e.what();
  }
  // A key that is no name: yaml-cpp's conversion threw past the parser (ilcan_learn_state_fuzz).
  try {
    (void)parse_learn_state(text + "[1]: 2\n", "s.yaml");
    FAIL() << "expected LearnStateError";
  } catch (const LearnStateError& e) {
    EXPECT_NE(std::string(e.what()).find("s.yaml:12: expected a key name"), std::string::npos)
        << e.what();
  }
  const std::string line = format_learn_state_line(initial_learn_state(Setting::kHybridLoad));
  std::string dup = line;
  dup.replace(dup.find("{gamma_u: "), 10, "{gamma_u: 0.5, gamma_u: ");  // in joint 1's flow map
  EXPECT_THROW((void)parse_learn_state(dup, "line"), LearnStateError) << dup;
}

}  // namespace
}  // namespace ilcan::ilc
