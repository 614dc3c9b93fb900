// drivers::TraceReportBuilder (`ilcan trace report`'s analysis) on small hand-made traces, one
// per section of the report, each figure worked out by hand: SYNC period, jitter and its
// histogram, a second SYNC producer, SYNC -> TPDO1 latency, the CiA 402 state timeline, EMCY,
// heartbeat gaps and NMT states, NMT commands, RPDO coherence, bus load per window, error
// frames, the master's heartbeat and foreign heartbeats; frames classified once; a stream in
// batches; and timestamps that step back or saturate past 2262.
#include "ilcan/drivers/trace_report.hpp"

#include <gtest/gtest.h>

#include <array>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "ilcan/drivers/bus_load.hpp"
#include "ilcan/drivers/candump_log.hpp"
#include "ilcan/drivers/frame_directory.hpp"

namespace d = ilcan::drivers;

namespace {

constexpr std::int64_t kUs = 1'000;
constexpr std::int64_t kMs = 1'000'000;
constexpr std::int64_t kT0 = 1'700'000'000LL * 1'000'000'000;  // the traces' first second [ns]

// Two 1 Mbit/s buses: j1 (node 1) and j2 (node 2) on can0, j3 (node 4) and the IMU (node 20)
// on can1; master node 127 with a 5 ms heartbeat; T = 1000 us.
d::TraceReportSetup setup() {
  d::TraceReportSetup s;
  s.buses = {{"can0", "can0", {1'000'000, 0}}, {"can1", "can1", {1'000'000, 0}}};
  s.drives = {{"j1", 0, 1}, {"j2", 0, 2}, {"j3", 1, 4}};
  s.imu = d::TraceReportDevice{"imu", 1, 20};
  s.master_node = 127;
  s.master_heartbeat_ms = 5;
  s.sync_period_us = 1000;
  s.keep_series = true;
  return s;
}

d::FrameDirectory directory() {
  const std::vector<d::DeviceNode> devices = {
      {0, 1, 0}, {0, 2, 1}, {1, 4, 2}, {1, 20, d::kImuDevice}};
  return d::FrameDirectory(2, devices, 127);
}

// A candump line `rest` ("can0 080#") at kT0 + t_us.
std::string at_us(std::int64_t t_us, const std::string& rest) {
  char b[40];
  std::snprintf(b, sizeof b, "(%lld.%06lld) ",
                static_cast<long long>(1'700'000'000 + t_us / 1'000'000),
                static_cast<long long>(t_us % 1'000'000));
  return b + rest + "\n";
}

d::CandumpLog parse(const std::string& text) { return d::parse_candump(text, "test.log"); }

d::TraceReport report(const std::string& text, d::TraceReportSetup s = setup()) {
  d::TraceReportBuilder b(std::move(s), directory());
  b.add(parse(text));
  return b.finish();
}

TEST(TraceReport, SyncPeriodJitterAndHistogram) {
  // Intervals 1000, 1010, 980, 1010 us: dt - T = 0, +10, -20, +10 us.
  std::string t;
  for (const std::int64_t us : {0, 1000, 2010, 2990, 4000}) t += at_us(us, "can0 080#");
  const d::SyncReport s = report(t).buses[0].sync;
  EXPECT_EQ(s.frames, 5U);
  EXPECT_EQ(s.intervals.count, 4U);
  EXPECT_EQ(s.intervals.min, 980 * kUs);
  EXPECT_EQ(s.intervals.p50, 1010 * kUs);  // sorted 980 1000 1010 1010: element round(1.5) = 2
  EXPECT_EQ(s.intervals.max, 1010 * kUs);
  EXPECT_EQ(s.intervals.values,
            (std::vector<std::int64_t>{1000 * kUs, 1010 * kUs, 980 * kUs, 1010 * kUs}));
  // |dt - T| sorted 0 10 10 20 us: p50 element 2, p99 element round(2.97) = 3.
  EXPECT_EQ(s.jitter_p50, 10 * kUs);
  EXPECT_EQ(s.jitter_p99, 20 * kUs);
  EXPECT_EQ(s.jitter_max, 20 * kUs);
  std::array<std::uint64_t, d::SyncReport::kBins> h{};
  h[11] = 1;  // [0, 10) us
  h[12] = 2;  // [10, 20) us
  h[9] = 1;   // [-20, -10) us
  EXPECT_EQ(s.histogram, h);
  EXPECT_EQ(s.fast, 0U);
  EXPECT_FALSE(s.second_producer);
  // The other bus saw no SYNC.
  EXPECT_EQ(report(t).buses[1].sync.frames, 0U);
  EXPECT_EQ(report(t).buses[1].sync.intervals.count, 0U);
}

TEST(TraceReport, HistogramClampsBeyondHundredMicroseconds) {
  // dt - T = -400 us (fast, bin 0) and +1000 us (bin 21).
  const d::SyncReport s =
      report(at_us(0, "can0 080#") + at_us(600, "can0 080#") + at_us(2600, "can0 080#"))
          .buses[0]
          .sync;
  EXPECT_EQ(s.histogram[0], 1U);
  EXPECT_EQ(s.histogram[21], 1U);
  EXPECT_EQ(s.fast, 0U);  // 600 us is not under T/2
  EXPECT_EQ(s.jitter_max, 1000 * kUs);
}

TEST(TraceReport, ASecondSyncProducer) {
  // A second producer 300 us after each SYNC: every other interval 300 us (< T/2).
  std::string t;
  for (int i = 0; i < 5; ++i) {
    t += at_us(i * 1000, "can1 080#");
    t += at_us(i * 1000 + 300, "can1 080#");
  }
  const d::SyncReport s = report(t).buses[1].sync;
  EXPECT_EQ(s.intervals.count, 9U);
  EXPECT_EQ(s.fast, 5U);  // the 300 us ones; the 700 us ones are not under 500 us
  EXPECT_TRUE(s.second_producer);
}

TEST(TraceReport, SyncToTpdo1Latency) {
  const std::string tpdo = "can0 181#3702000000000000";                       // operation enabled
  const d::TraceReport r = report(at_us(0, "can0 080#") + at_us(120, tpdo) +  // 120 us
                                  at_us(1000, "can0 080#") + at_us(1150, tpdo) +  // 150 us
                                  at_us(1200, "can0 182#3702000000000000") +      // j2 200 us
                                  at_us(2000, "can0 080#") + at_us(3500, tpdo) +  // none: > T
                                  at_us(3600, "can1 184#3702000000000000"));      // no SYNC on can1
  EXPECT_EQ(r.nodes[0].latency.values, (std::vector<std::int64_t>{120 * kUs, 150 * kUs}));
  EXPECT_EQ(r.nodes[0].latency.min, 120 * kUs);
  EXPECT_EQ(r.nodes[0].latency.p50, 150 * kUs);  // element round(0.5) = 1
  EXPECT_EQ(r.nodes[0].latency.max, 150 * kUs);
  EXPECT_EQ(r.nodes[0].statuswords, 3U);
  EXPECT_EQ(r.nodes[1].latency.values, (std::vector<std::int64_t>{200 * kUs}));
  EXPECT_EQ(r.nodes[2].latency.count, 0U);
  EXPECT_EQ(r.nodes[2].statuswords, 1U);
}

TEST(TraceReport, ATpdo1StampedBeforeItsSyncIsNoLatency) {
  // Time steps back: the TPDO1 is 500 us before the SYNC that precedes it in the file (found
  // by ilcan_trace_report_fuzz: a latency of -500 us, printed as the minimum).
  const d::TraceReport r =
      report(at_us(1000, "can0 080#") + at_us(500, "can0 181#3702000000000000") +
             at_us(2000, "can0 080#") + at_us(2300, "can0 181#3702000000000000"));
  EXPECT_EQ(r.nodes[0].latency.values, (std::vector<std::int64_t>{300 * kUs}));
  EXPECT_EQ(r.nodes[0].statuswords, 2U);
}

TEST(TraceReport, ATpdo1WrittenAfterALaterSyncIsMeasuredFromItsOwn) {
  // A second SYNC producer's frame (300 us) written ahead of a TPDO1 stamped 211 us after the
  // first SYNC (cli.trace_report's two-sync.log): 211 us, not -89 us.
  const d::TraceReport r = report(at_us(0, "can0 080#") + at_us(300, "can0 080#") +
                                  at_us(211, "can0 181#3702000000000000") +
                                  at_us(1000, "can0 080#") + at_us(1300, "can0 080#") +
                                  at_us(1350, "can0 181#3702000000000000"));  // 50 us after 1300
  EXPECT_EQ(r.nodes[0].latency.values, (std::vector<std::int64_t>{211 * kUs, 50 * kUs}));
}

TEST(TraceReport, Cia402StateTimeline) {
  const d::TraceReport r =
      report(at_us(0, "can0 181#5002000000000000") +   // switch on disabled
             at_us(10, "can0 181#5002000000000000") +  // the same: no event
             at_us(20, "can0 581#4B41600021020000") +  // SDO upload of 0x6041: ready
             at_us(30, "can0 181#3702000000000000") +  // operation enabled
             at_us(40, "can0 181#1802000000000000") +  // fault
             at_us(50, "can0 581#4B41600018020000") +  // SDO: fault again, no event
             at_us(60, "can0 581#4B42600018020000"));  // 0x6042: not a statusword
  const d::NodeReport& n = r.nodes[0];
  EXPECT_EQ(n.statuswords, 6U);
  ASSERT_EQ(n.states.size(), 4U);
  EXPECT_EQ(n.states[0].t_ns, kT0);
  EXPECT_EQ(n.states[0].text, "switch on disabled (statusword 0x0250, TPDO1)");
  EXPECT_EQ(n.states[1].t_ns, kT0 + 20 * kUs);
  EXPECT_EQ(n.states[1].text, "ready to switch on (statusword 0x0221, SDO)");
  EXPECT_EQ(n.states[2].text, "operation enabled (statusword 0x0237, TPDO1)");
  EXPECT_EQ(n.states[3].t_ns, kT0 + 40 * kUs);
  EXPECT_EQ(n.states[3].text, "fault (statusword 0x0218, TPDO1)");
  EXPECT_TRUE(r.nodes[1].states.empty());
}

TEST(TraceReport, EmcyWithItsText) {
  const d::TraceReport r = report(at_us(5, "can0 081#1023030102030405") +
                                  at_us(6, "can0 082#10"));  // too short: unmapped
  ASSERT_EQ(r.nodes[0].emcy.size(), 1U);
  EXPECT_EQ(r.nodes[0].emcy[0].t_ns, kT0 + 5 * kUs);
  EXPECT_EQ(r.nodes[0].emcy[0].text,
            "node 1: EMCY 0x2310 over-current (continuous, device output side), error register "
            "0x03 (generic, current), vendor 01 02 03 04 05");
  EXPECT_TRUE(r.nodes[1].emcy.empty());
  EXPECT_EQ(r.unmapped, 1U);
}

TEST(TraceReport, HeartbeatGapsAgainstTheMedian) {
  // Beats at 0, 100, 200, 500, 600 ms: gaps 100 100 300 100, median 100 ms, one > 150 ms.
  std::string t = at_us(0, "can0 701#00");  // boot-up
  for (const std::int64_t ms : {100, 200, 500, 600}) t += at_us(ms * 1000, "can0 701#05");
  const d::NodeReport n = report(t).nodes[0];
  EXPECT_EQ(n.beats, 5U);
  EXPECT_EQ(n.beat_gaps.count, 4U);
  EXPECT_EQ(n.beat_gaps.max, 300 * kMs);
  EXPECT_DOUBLE_EQ(n.expected_beat_ms, 100.0);
  EXPECT_FALSE(n.expected_from_sdo);
  EXPECT_EQ(n.late_beats, 1U);
  ASSERT_EQ(n.nmt_states.size(), 2U);
  EXPECT_EQ(n.nmt_states[0].text, "boot-up");
  EXPECT_EQ(n.nmt_states[1].text, "operational");
  EXPECT_EQ(n.nmt_states[1].t_ns, kT0 + 100 * kMs);
}

TEST(TraceReport, HeartbeatGapsAgainstTheProducerTimeWrittenBySdo) {
  // The master writes 0x1017 = 200 ms: the 290 ms gap is not late (<= 1.5 x 200 ms; against
  // the median, 100 ms, it would be).
  std::string t = at_us(0, "can0 601#2B171000C8000000");
  for (const std::int64_t ms : {0, 100, 200, 490}) t += at_us(ms * 1000 + 1, "can0 701#05");
  const d::NodeReport n = report(t).nodes[0];
  EXPECT_TRUE(n.expected_from_sdo);
  EXPECT_DOUBLE_EQ(n.expected_beat_ms, 200.0);
  EXPECT_EQ(n.late_beats, 0U);
  EXPECT_EQ(report(t).nodes[1].beats, 0U);
}

TEST(TraceReport, NmtCommands) {
  const d::TraceReport r = report(at_us(0, "can0 000#0100") + at_us(1, "can1 000#8204") +
                                  at_us(2, "can0 000#01"));  // too short
  ASSERT_EQ(r.nmt.size(), 2U);
  EXPECT_EQ(r.nmt[0].text, "start to all nodes on can0");
  EXPECT_EQ(r.nmt[1].text, "reset communication to node 4 on can1");
  EXPECT_EQ(r.nmt[1].t_ns, kT0 + 1 * kUs);
  EXPECT_EQ(r.unmapped, 1U);
}

TEST(TraceReport, RpdoCoherence) {
  const std::string j1 = "can0 201#0F000000", j2 = "can0 202#0F000000";
  const d::TraceReport r = report(at_us(0, j1) + at_us(1, j2) + at_us(1000, "can0 080#") +  // whole
                                  at_us(1100, j1) + at_us(2000, "can0 080#") +  // j2 missing
                                  at_us(2100, j1) + at_us(2200, j1) + at_us(2300, j2) +
                                  at_us(3000, "can0 080#") +  // j1 twice
                                  at_us(4000, "can0 080#"));  // no setpoint: no cycle
  const d::BusReport& b = r.buses[0];
  EXPECT_EQ(b.rpdo_cycles, 3U);
  EXPECT_EQ(b.split_cycles, 2U);
  ASSERT_EQ(b.splits.size(), 2U);
  EXPECT_EQ(b.splits[0].t_ns, kT0 + 2000 * kUs);
  EXPECT_EQ(b.splits[0].text, "setpoints of j2 missing from this SYNC window");
  EXPECT_EQ(b.splits[1].t_ns, kT0 + 3000 * kUs);
  EXPECT_EQ(b.splits[1].text, "a setpoint twice in one SYNC window (split cycle)");
  EXPECT_EQ(r.buses[1].rpdo_cycles, 0U);
}

TEST(TraceReport, BusLoadPerWindow) {
  // Frames at 0, 50 ms (window 0), 150 ms (window 1), 290 ms (window 2, 90 ms of it); the
  // busy time is each frame's exact wire time at 1 Mbit/s.
  const d::BusTiming timing{1'000'000, 0};
  const d::CandumpLog log =
      parse(at_us(0, "can0 080#") + at_us(50'000, "can0 181#3702000000000000") +
            at_us(150'000, "can0 701#05") + at_us(290'000, "can0 080#"));
  std::vector<std::int64_t> wire;
  for (const d::LogEntry& e : log.entries) wire.push_back(d::exact_wire_time_ns(e.frame, timing));
  const double w = 100.0 * kMs;
  const std::vector<double> expect = {static_cast<double>(wire[0] + wire[1]) / w,
                                      static_cast<double>(wire[2]) / w,
                                      static_cast<double>(wire[3]) / w * w / (90.0 * kMs)};
  const d::LoadReport l =
      report(at_us(0, "can0 080#") + at_us(50'000, "can0 181#3702000000000000") +
             at_us(150'000, "can0 701#05") + at_us(290'000, "can0 080#"))
          .buses[0]
          .load;
  ASSERT_EQ(l.windows.size(), 3U);
  for (std::size_t i = 0; i < 3; ++i) EXPECT_DOUBLE_EQ(l.windows[i], expect[i]) << i;
  EXPECT_EQ(l.start_ns, kT0);
  EXPECT_DOUBLE_EQ(l.mean, (expect[0] + expect[1] + expect[2]) / 3);
  EXPECT_EQ(l.max_window, 0U);  // SYNC + TPDO1 beat one frame per window
  EXPECT_DOUBLE_EQ(l.max, expect[0]);
  EXPECT_EQ(l.outside, 0U);
}

TEST(TraceReport, ErrorFramesAndTheWorstBusState) {
  const d::TraceReport r = report(at_us(0, "can1 20000004#0010000000000000") +  // rx-passive
                                  at_us(1, "can1 20000040#0000000000007F80") +  // bus-off
                                  at_us(2, "can1 20000004#0004000000000000"));  // rx-warning
  const d::BusReport& b = r.buses[1];
  EXPECT_EQ(b.error_frames, 3U);
  EXPECT_EQ(b.worst, d::BusCondition::kBusOff);
  ASSERT_EQ(b.errors.size(), 3U);
  EXPECT_EQ(b.errors[1].text, "bus-off; tx_err=127 rx_err=128");
  EXPECT_EQ(b.frames, 3U);
  EXPECT_EQ(r.buses[0].worst, d::BusCondition::kUnknown);
}

TEST(TraceReport, MasterHeartbeatAtItsRateAndTooFast) {
  std::string t;
  for (int i = 0; i < 4; ++i) t += at_us(i * 5000, "can0 77F#05");  // 5 ms: as configured
  for (int i = 0; i < 4; ++i) t += at_us(i * 2000, "can1 77F#05");  // 2 ms: two producers
  const d::TraceReport r = report(t);
  EXPECT_EQ(r.buses[0].master.beats, 4U);
  EXPECT_EQ(r.buses[0].master.gaps.p50, 5 * kMs);
  EXPECT_FALSE(r.buses[0].master.too_fast);
  EXPECT_EQ(r.buses[1].master.gaps.p50, 2 * kMs);
  EXPECT_TRUE(r.buses[1].master.too_fast);
  EXPECT_TRUE(r.second_master);
  EXPECT_FALSE(report(at_us(0, "can0 77F#05") + at_us(5000, "can0 77F#05")).second_master);
}

TEST(TraceReport, ForeignHeartbeatsAreASecondMaster) {
  // Node 85 on can1, twice; node 1 (j1's id) on can1, where j1 is not; 0x7FF is no heartbeat.
  const d::TraceReport r = report(at_us(0, "can1 755#05") + at_us(1, "can1 755#05") +
                                  at_us(2, "can1 701#05") + at_us(3, "can1 7FF#05"));
  ASSERT_EQ(r.foreign_heartbeats.size(), 2U);
  EXPECT_EQ(r.foreign_heartbeats[0].node, 1U);
  EXPECT_EQ(r.foreign_heartbeats[0].count, 1U);
  EXPECT_EQ(r.foreign_heartbeats[1].node, 85U);
  EXPECT_EQ(r.foreign_heartbeats[1].count, 2U);
  EXPECT_EQ(r.foreign_heartbeats[1].bus, 1U);
  EXPECT_EQ(r.nodes[0].beats, 0U);  // not j1's heartbeat
  EXPECT_EQ(r.unmapped, 1U);
  EXPECT_TRUE(r.second_master);
}

TEST(TraceReport, EveryFrameClassifiedOnce) {
  const d::TraceReport r =
      report(at_us(0, "can0 080#") + at_us(1, "can0 201#0F000000") +
             at_us(2, "can0 181#3702000000000000") + at_us(3, "vcan9 080#") +
             at_us(4, "can1 20000004#0010000000000000") + at_us(5, "can1 185#3702000000000000") +
             at_us(6, "can0 12345678#00"));
  EXPECT_EQ(r.frames, 7U);
  EXPECT_EQ(r.entries, 7U);
  EXPECT_EQ(r.unknown_interface_frames, 1U);
  EXPECT_EQ(r.buses[0].frames, 4U);
  EXPECT_EQ(r.buses[1].frames, 2U);
  EXPECT_EQ(r.buses[1].error_frames, 1U);
  const auto role = [&](std::size_t b, d::FrameRole k) {
    return r.buses[b].roles[static_cast<std::size_t>(k)];
  };
  EXPECT_EQ(role(0, d::FrameRole::kSync), 1U);
  EXPECT_EQ(role(0, d::FrameRole::kDriveRpdo1), 1U);
  EXPECT_EQ(role(0, d::FrameRole::kDriveTpdo1), 1U);
  EXPECT_EQ(role(0, d::FrameRole::kUnknown), 1U);      // the 29-bit id
  EXPECT_EQ(role(1, d::FrameRole::kForeignNode), 1U);  // a TPDO1 of node 5: no device
  EXPECT_EQ(r.t0_ns, kT0);
  EXPECT_EQ(r.t_last_ns, kT0 + 6 * kUs);
}

TEST(TraceReport, BatchesGiveTheReportOfOne) {
  std::string t;
  for (int i = 0; i < 6; ++i) {
    t += at_us(i * 1000, "can0 080#");
    t += at_us(i * 1000 + 100, "can0 181#3702000000000000");
    t += at_us(i * 1000 + 200, i == 3 ? "can0 202#00000000" : "can0 201#00000000");
    if (i == 4) t += at_us(i * 1000 + 300, "can1 184#1802000000000000");
  }
  const d::CandumpLog all = parse(t);
  d::TraceReportBuilder b(setup(), directory());
  // Batch one knows can0 only, as the streaming reader would.
  d::CandumpLog first, second;
  first.interfaces = {all.interfaces[0]};
  first.entries.assign(all.entries.begin(), all.entries.begin() + 7);
  second.interfaces = all.interfaces;
  second.entries.assign(all.entries.begin() + 7, all.entries.end());
  b.add(first);
  b.add(second);
  const d::TraceReport streamed = b.finish();
  EXPECT_EQ(streamed, report(t));
  EXPECT_EQ(streamed.buses[0].split_cycles, 2U);  // j1, then j2 missing (SYNCs 4 and 5)
  // finish() started the builder over.
  EXPECT_EQ(b.finish().frames, 0U);
}

TEST(TraceReport, IntervalsOfStampsThatStepBackOrSaturate) {
  // A stamp past 2262 saturates to INT64_MAX; the step back to 0 after it is an interval of
  // INT64_MIN + 1: dt - T saturates (it overflowed before minus_period).
  const d::TraceReport r =
      report(std::string("(0000000000.000000) can0 080#\n") +
             "(18446744073709551615.999999) can0 080#\n" + "(0000000000.000000) can0 080#\n");
  const d::SyncReport& s = r.buses[0].sync;
  constexpr std::int64_t kMax = std::numeric_limits<std::int64_t>::max();
  EXPECT_EQ(s.intervals.values, (std::vector<std::int64_t>{kMax, -kMax}));
  EXPECT_EQ(s.jitter_max, kMax);
  EXPECT_EQ(s.histogram[0] + s.histogram[21], 2U);
  EXPECT_EQ(s.fast, 1U);
  EXPECT_EQ(r.buses[0].load.outside, 1U);  // the stamp past 2262: days after the first
}

TEST(TraceReport, ASetupThatDoesNotFitThrows) {
  d::TraceReportSetup s = setup();
  s.sync_period_us = 0;
  EXPECT_THROW(d::TraceReportBuilder(s, directory()), std::invalid_argument);
  s = setup();
  s.drives[1].bus = 2;
  EXPECT_THROW(d::TraceReportBuilder(s, directory()), std::invalid_argument);
  s = setup();
  s.buses.pop_back();
  EXPECT_THROW(d::TraceReportBuilder(s, directory()), std::invalid_argument);
}

}  // namespace
