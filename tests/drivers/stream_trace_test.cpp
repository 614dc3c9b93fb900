// Streaming a trace (issue 20, item 5): the batches, put together, are exactly what the whole
// reader returns — DROPCOUNT lines stamped across batch boundaries and at the end included —
// and no batch holds more than one chunk's entries.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "ilcan/drivers/candump_log.hpp"
#include "ilcan/drivers/trace_formats.hpp"
#include "ilcan/drivers/trace_stats.hpp"

using namespace ilcan::drivers;

namespace {

std::string write_log(const std::string& name, const std::string& text) {
  const auto path = std::filesystem::temp_directory_path() /
                    ("ilcan-stream-" + std::to_string(::getpid()) + "-" + name);
  std::ofstream(path, std::ios::binary) << text;
  return path.string();
}

// ~3 MB: frames on two interfaces, a DROPCOUNT now and then, a run of 30000 DROPCOUNT lines
// (2 MB: it spans chunk boundaries, so entries wait for the next frame's timestamp across
// batches), and DROPCOUNT lines at the very end (stamped with the last frame's time).
std::string sample_log() {
  std::string t;
  char line[128];
  for (int i = 0; i < 20000; ++i) {
    std::snprintf(line, sizeof line, "(1700000000.%06d) %s %03X#%02X11223344\n", i % 1000000,
                  i % 3 == 0 ? "can1" : "can0", 0x180 + i % 7, i & 0xFF);
    t += line;
    if (i % 997 == 0) t += "DROPCOUNT: dropped 2 CAN frames on 'can0' socket (total drops 9)\n";
    if (i == 9000)
      for (int k = 0; k < 30000; ++k)
        t += "DROPCOUNT: dropped 1 CAN frame on 'can2' socket (total drops 1)\n";
  }
  t += "DROPCOUNT: dropped 3 CAN frames on 'can1' socket (total drops 12)\n";
  t += "DROPCOUNT: dropped 4 CAN frames on 'can1' socket (total drops 16)\n";
  return t;
}

TEST(StreamTrace, BatchesPutTogetherAreTheWholeLog) {
  const std::string path = write_log("a.log", sample_log());
  const CandumpLog whole = read_candump_file(path);
  std::vector<LogEntry> streamed;
  std::size_t batches = 0;
  std::size_t largest = 0;
  std::vector<std::string> names_seen;
  const CandumpLog rest = stream_trace_file(path, [&](const CandumpLog& b) {
    ++batches;
    largest = std::max(largest, b.entries.size());
    for (const LogEntry& e : b.entries) {
      ASSERT_LT(e.iface, b.interfaces.size());
      streamed.push_back(e);
    }
    names_seen = b.interfaces;
  });
  std::filesystem::remove(path);
  ASSERT_EQ(streamed.size(), whole.entries.size());
  for (std::size_t i = 0; i < streamed.size(); ++i) ASSERT_EQ(streamed[i], whole.entries[i]) << i;
  EXPECT_EQ(rest.interfaces, whole.interfaces);
  EXPECT_EQ(names_seen, whole.interfaces);
  EXPECT_EQ(rest.iface_width, whole.iface_width);
  EXPECT_TRUE(rest.entries.empty());
  EXPECT_GE(batches, 4U);
  // A batch is one 256 KiB chunk's lines (≥ 64 bytes each here), or the run of DROPCOUNT
  // lines that waited for a timestamp.
  EXPECT_LE(largest, 30000U + (256U << 10U) / 40U);
  // The DROPCOUNTs at the end carry the last frame's time.
  EXPECT_EQ(streamed.back().kind, LogEntry::Kind::kDropCount);
  EXPECT_EQ(streamed.back().t_ns(), whole.entries[whole.entries.size() - 3].t_ns());
}

TEST(StreamTrace, AMalformedLineStopsTheStreamWithItsLine) {
  std::string t = sample_log();
  t.insert(t.find("(1700000000.015000)"), "(1700000000.015000) can0 12G#00\n");
  const std::string path = write_log("bad.log", t);
  std::size_t before = 0;
  try {
    (void)stream_trace_file(path, [&](const CandumpLog& b) { before += b.entries.size(); });
    ADD_FAILURE() << "no error";
  } catch (const CandumpError& e) {
    EXPECT_NE(std::string(e.what()).find("bad.log:"), std::string::npos) << e.what();
  }
  std::filesystem::remove(path);
  EXPECT_GT(before, 0U);
}

// ASC and TRC stream too (a 2 GB ASC file needs no more memory than a candump log): their
// batches, put together, are what the whole reader returns, and no batch is the whole file.
void expect_streams_like_whole(const std::string& name, const std::string& text) {
  const std::string path = write_log(name, text);
  TraceFormat f = TraceFormat::kCandump;
  const CandumpLog whole = read_trace_file(path, {}, &f);
  ASSERT_NE(f, TraceFormat::kCandump) << name;
  std::vector<LogEntry> streamed;
  std::size_t batches = 0, largest = 0;
  const CandumpLog rest = stream_trace_file(path, [&](const CandumpLog& b) {
    ++batches;
    largest = std::max(largest, b.entries.size());
    for (const LogEntry& e : b.entries) {
      ASSERT_LT(e.iface, b.interfaces.size());
      streamed.push_back(e);
    }
  });
  std::filesystem::remove(path);
  ASSERT_EQ(streamed.size(), whole.entries.size()) << name;
  for (std::size_t i = 0; i < streamed.size(); ++i) ASSERT_EQ(streamed[i], whole.entries[i]) << i;
  EXPECT_EQ(rest.interfaces, whole.interfaces);
  EXPECT_EQ(rest.ignored_lines, whole.ignored_lines);
  EXPECT_TRUE(rest.entries.empty());
  EXPECT_GE(batches, 4U) << name;
  EXPECT_LE(largest, 16384U) << name;
}

TEST(StreamTrace, AscAndTrcStreamInBatches) {
  std::string asc = "date Mon Dec 25 10:00:00.000 am 2026\nbase hex  timestamps absolute\n"
                    "internal events logged\nBegin Triggerblock Mon Dec 25 10:00:00.000 am 2026\n";
  std::string trc = ";$FILEVERSION=2.1\n;$STARTTIME=46016.4166666667\n"
                    ";$COLUMNS=N,O,T,B,I,d,R,L,D\n";
  char line[160];
  for (int i = 0; i < 60000; ++i) {
    std::snprintf(line, sizeof line, "%d.%06d %d  %X             Rx   d 2 %02X 11\n", i / 1000,
                  (i % 1000) * 1000, 1 + i % 2, 0x180 + i % 7, i & 0xFF);
    asc += line;
    if (i % 5000 == 0) asc += std::to_string(i / 1000) + ".000500 1 Statistic: D 0 R 0 XD 0\n";
    std::snprintf(line, sizeof line, "%7d %13.3f DT %d %08X Rx - 2    %02X 11\n", i + 1,
                  i * 1.0, 1 + i % 3, 0x180 + i % 7, i & 0xFF);
    trc += line;
  }
  asc += "End TriggerBlock\n";
  expect_streams_like_whole("s.asc", asc);
  expect_streams_like_whole("s.trc", trc);
}

}  // namespace

namespace {

// The histogram behind the streamed statistics: the same order statistics as a sorted copy of
// every value, and each value's first occurrence (what trace stats' first gap is).
TEST(ValueHistogram, GivesTheOrderStatisticsOfAllValues) {
  ValueHistogram h;
  std::vector<std::int64_t> all;
  std::uint64_t x = 12345;
  for (int i = 0; i < 20000; ++i) {
    x = x * 6364136223846793005ULL + 1442695040888963407ULL;
    const auto v = static_cast<std::int64_t>((x >> 33) % 700) * 1000 - 20000;  // µs steps
    h.add(v, i);
    all.push_back(v);
  }
  ASSERT_EQ(h.count(), all.size());
  const auto bins = h.sorted();
  std::vector<std::int64_t> s = all;
  std::sort(s.begin(), s.end());
  for (const std::uint64_t k : {0ULL, 1ULL, 9999ULL, 10000ULL, 19998ULL, 19999ULL})
    EXPECT_EQ(nth_value(bins, k), s[k]) << k;
  for (const auto& b : bins) {
    const auto it = std::find(all.begin(), all.end(), b.value);
    EXPECT_EQ(b.first, static_cast<std::uint64_t>(it - all.begin()));
    EXPECT_EQ(b.first_at, it - all.begin());
    EXPECT_EQ(b.count, static_cast<std::uint64_t>(std::count(all.begin(), all.end(), b.value)));
  }
  EXPECT_LE(bins.size(), 700U);
}

}  // namespace

namespace {

// CandumpLog::time_steps: the frame lines whose timestamp goes back, with the first one's
// line, kept across batches of a stream (the reader's lines, not the batch's entries).
TEST(TimeSteps, AStepBackLateInAStreamIsNamedWithItsLine) {
  std::string t = "# a comment line, ignored but counted as a line\n" + sample_log();
  std::size_t line = 1;
  std::size_t at = 0;
  for (int n = 0; n < 40000; ++n) at = t.find('\n', at) + 1;  // past the 2 MB DROPCOUNT run
  for (std::size_t i = 0; i < at; ++i) line += t[i] == '\n';
  t.insert(at, "(1699999999.000000) can0 123#00\n");  // goes back about 1 s
  t.insert(at + 32, "(1699999999.000000) can0 123#00\n");  // equal: no step
  const std::string path = write_log("back.log", t);
  const CandumpLog rest = stream_trace_file(path, [](const CandumpLog&) {});
  const CandumpLog whole = read_candump_file(path);
  std::filesystem::remove(path);
  EXPECT_EQ(rest.time_steps.back, 1U);  // the step forward after it is none
  EXPECT_EQ(rest.time_steps.first_line, line);
  EXPECT_EQ(rest.time_steps.first_ns, 1'699'999'999'000'000'000);
  EXPECT_GT(rest.time_steps.previous_ns, 1'700'000'000'000'000'000);
  EXPECT_EQ(whole.time_steps.back, rest.time_steps.back);
  EXPECT_EQ(whole.time_steps.first_line, rest.time_steps.first_line);
}

TEST(TimeSteps, EqualStampsAreNoStepAndAscLinesAreCounted) {
  const CandumpLog same =
      parse_candump("(1.000000) can0 123#\n(1.000000) can1 123#\n(2.000000) can0 123#\n");
  EXPECT_EQ(same.time_steps.back, 0U);
  EXPECT_EQ(same.time_steps.first_line, 0U);
  const CandumpLog asc = parse_asc(
      "date Thu Dec 24 10:00:00.000 am 2026\n"
      "base hex  timestamps absolute\n"
      "Begin Triggerblock Thu Dec 24 10:00:00.000 am 2026\n"
      "   0.500000 1  80             Rx   d 0\n"
      "   0.100000 2  80             Rx   d 0\n"
      "End TriggerBlock\n");
  EXPECT_EQ(asc.time_steps.back, 1U);
  EXPECT_EQ(asc.time_steps.first_line, 5U);
  EXPECT_EQ(asc.time_steps.previous_ns - asc.time_steps.first_ns, 400'000'000);
}

}  // namespace
