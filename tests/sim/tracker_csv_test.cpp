// The tracker CSV reader (sim/sensors.hpp) against what a careless hand or a broken tool writes
// (issue 15, reproducer 10: NaN, inf, 1e308, a NaN time, trailing junk and a fifth column were
// accepted, and `ilcan estimate` then printed "KKF-EM nan mm" with exit 0).
#include <gtest/gtest.h>

#include <fstream>
#include <string>

#include "ilcan/sim/sensors.hpp"

using namespace ilcan;

namespace {

std::string write(const std::string& name, const std::string& text) {
  const std::string p = ::testing::TempDir() + name;
  std::ofstream(p, std::ios::binary) << text;
  return p;
}

std::string error_of(const std::string& text) {
  try {
    (void)sim::read_tracker_csv(write("tracker.csv", text));
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

TEST(TrackerCsv, WhatTheWriterWritesReadsBack) {
  std::vector<sim::TrackerSample> s{{0.001, {0.5, -0.25, 1.0}}, {0.002, {0.5, -0.2499, 1.0}}};
  const std::string p = ::testing::TempDir() + "tracker-ok.csv";
  sim::write_tracker_csv(p, s);
  const auto r = sim::read_tracker_csv(p);
  ASSERT_EQ(r.size(), 2U);
  EXPECT_EQ(r[1].t_s, 0.002);
  EXPECT_EQ(r[1].p_WE(1), -0.2499);
  // CRLF line ends (a file that went through Windows) are fine.
  EXPECT_EQ(error_of("t_s,x_m,y_m,z_m\r\n0.001,0.5,0,1\r\n"), "");
}

TEST(TrackerCsv, EveryReproducerIsRefusedWithItsLine) {
  const std::string h = "t_s,x_m,y_m,z_m\n0.001,0.5,0,1\n";
  struct Case {
    const char* line;
    const char* says;
  };
  for (const Case c : {Case{"0.002,nan,0,1", "finite"}, Case{"0.002,inf,0,1", "finite"},
                       Case{"0.002,1e308,0,1", "within 100"}, Case{"nan,0.5,0,1", "finite"},
                       Case{"0.002,0.5,0,1junk", "exactly 4"}, Case{"0.002,0.5,0,1,7", "exactly 4"},
                       Case{"0.002,0.5,0", "exactly 4"}, Case{"0.001,0.5,0,1", "later than"},
                       Case{"-1,0.5,0,1", "later than"}}) {
    SCOPED_TRACE(c.line);
    const std::string m = error_of(h + c.line + "\n");
    EXPECT_NE(m.find("tracker.csv:3: "), std::string::npos) << m;
    EXPECT_NE(m.find(c.says), std::string::npos) << m;
  }
  EXPECT_NE(error_of("time,x,y,z\n").find(":1: expected the header"), std::string::npos);
  EXPECT_NE(error_of("").find(":1: empty"), std::string::npos);
}

}  // namespace
