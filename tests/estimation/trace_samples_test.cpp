// Trace → samples: the frame → sample rule on synthetic traces written with the drivers'
// encoders and format_candump (exact expectations, every defect on purpose), the real candump
// capture of examples/robot-1khz.log, small bad trace files, and a lockstep run of the real
// emulated drives and IMU (DeviceRig) whose frames the decoder must turn back into what the
// devices did.
#include "ilcan/estimation/trace_samples.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <functional>
#include <numbers>
#include <string>
#include <vector>

#include "ilcan/config/robot_config.hpp"
#include "ilcan/drivers/canopen.hpp"
#include "ilcan/drivers/canopen_boot.hpp"
#include "ilcan/drivers/cia402.hpp"
#include "ilcan/drivers/pdo.hpp"
#include "ilcan/drivers/sdo_runner.hpp"
#include "ilcan/sim/device_rig.hpp"

using namespace ilcan;
using namespace ilcan::estimation;
namespace co = drivers::canopen;

namespace {

constexpr std::int64_t kT0 = 1'700'000'000'000'000'000;  // [ns]
constexpr std::int64_t kPeriod = 1'000'000;              // [ns]

const config::RobotConfig& default_config() {
  static const config::RobotConfig cfg =
      config::load_robot_config(std::string(ILCAN_SOURCE_DIR) + "/config/default.yaml");
  return cfg;
}

// Values the synthetic devices send in cycle k.
std::int32_t pos_of(int d, int k) { return 1000 * d + 37 * k; }
std::int16_t act_of(int d, int k) { return static_cast<std::int16_t>(10 * d + k % 50); }
std::int16_t cmd_of(int d, int k) { return static_cast<std::int16_t>(5 * d - k % 30); }
std::array<std::int16_t, 3> acc_of(int k) { return {static_cast<std::int16_t>(100 + k), -50, 300}; }
std::array<std::int16_t, 3> gyr_of(int k) { return {static_cast<std::int16_t>(k % 7), 2, -3}; }

// Frame kinds a tweak can act on.
enum Kind { kRpdo, kSync, kTpdo1, kTpdo2, kImu1, kImu2 };

// A synthetic trace of the default robot: per cycle k, per bus, RPDO1s of its drives, the
// SYNC, then TPDO1 (and TPDO2) of its drives, the IMU's TPDO1 and TPDO2 on can2.
struct Synth {
  const config::RobotConfig& cfg = default_config();
  int cycles = 20;
  bool velocity = false;  // drives send TPDO2
  std::vector<std::string> names{"can0", "can1", "can2"};
  std::int64_t bus_skew_ns = 20'000;  // SYNC of bus b later by b·skew
  // Returns how many copies of a frame to write (0 drops it, 2 duplicates it); dev: joint
  // 0..5, 6 the IMU, or the bus for a SYNC.
  std::function<int(int k, int dev, Kind kind)> copies = [](int, int, Kind) { return 1; };
  std::function<std::int64_t(int k)> sync_time = [](int k) { return kT0 + k * kPeriod; };
  std::function<std::uint16_t(int k)> counter = [](int k) { return static_cast<std::uint16_t>(k); };
  std::function<std::int32_t(int d, int k)> position = pos_of;
  std::function<std::uint16_t(int d, int k)> statusword = [](int, int) -> std::uint16_t {
    return 0x1237;
  };
  std::vector<drivers::LogEntry> extra;  // appended, then everything sorted by time
  int cut_after = -1;                    // keep only this many entries (a truncated capture)

  drivers::CandumpLog log() const {
    drivers::CandumpLog l;
    l.interfaces = names;
    std::vector<drivers::LogEntry>& e = l.entries;
    auto put = [&](int n, const drivers::CanFrame& f, std::int64_t t, std::uint16_t iface) {
      for (int c = 0; c < n; ++c) e.push_back(drivers::LogEntry::frame_entry(f, t + c, iface));
    };
    for (int k = 0; k < cycles; ++k) {
      const std::int64_t t = sync_time(k);
      for (int d = 0; d < 6; ++d) {
        const auto b = static_cast<std::uint16_t>(d / 3);
        const auto node = static_cast<std::uint8_t>(d + 1);
        const std::int64_t tb = t + b * bus_skew_ns;
        put(copies(k, d, kRpdo), co::encode_drive_rpdo1(node, {0x000F, cmd_of(d, k)}),
            tb - 400'000 + 10'000 * d, b);
        put(copies(k, d, kTpdo1),
            co::encode_drive_tpdo1(node, {statusword(d, k), position(d, k), act_of(d, k)}),
            tb + 100'000 + 10'000 * d, b);
        if (velocity)
          put(copies(k, d, kTpdo2), co::encode_drive_tpdo2(node, {300 * d + k}),
              tb + 150'000 + 10'000 * d, b);
      }
      for (std::uint16_t b = 0; b < 3; ++b)
        put(copies(k, b, kSync), drivers::CanFrame{.id = co::kSyncId}, t + b * bus_skew_ns, b);
      put(copies(k, 6, kImu1), co::encode_imu_tpdo(1, 20, {acc_of(k), counter(k)}),
          t + 2 * bus_skew_ns + 120'000, 2);
      put(copies(k, 6, kImu2), co::encode_imu_tpdo(2, 20, {gyr_of(k), counter(k)}),
          t + 2 * bus_skew_ns + 240'000, 2);
    }
    e.insert(e.end(), extra.begin(), extra.end());
    std::stable_sort(
        e.begin(), e.end(),
        [](const drivers::LogEntry& a, const drivers::LogEntry& b) { return a.t_ns() < b.t_ns(); });
    if (cut_after >= 0) e.resize(static_cast<std::size_t>(cut_after));
    return l;
  }
  std::string text() const { return drivers::format_candump(log()); }
  // Through the text, so that line numbers are known as in read_trace.
  TraceSamples decode(const TraceOptions& o = {}) const {
    const std::string t = text();
    const drivers::CandumpLog l = drivers::parse_candump(t, "synth.log");
    return decode_trace(cfg, l, o, entry_lines(t, l.entries.size()));
  }
};

template <class Fn>
std::string error_of(Fn&& fn) {
  try {
    fn();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "(no exception)";
}

bool has(const std::string& s, const std::string& part) {
  return s.find(part) != std::string::npos;
}

}  // namespace

TEST(TraceSamples, FrameToSampleRuleAndUnits) {
  const Synth syn;
  const TraceSamples s = syn.decode();
  const auto& cfg = syn.cfg;
  ASSERT_EQ(s.samples(), 20U);
  EXPECT_DOUBLE_EQ(s.period_s, 1e-3);
  EXPECT_EQ(s.report.defective_samples, 0U) << summarize(s.report);
  EXPECT_EQ(s.report.issues_total, 0U) << summarize(s.report);
  // The first RPDOs come before the first SYNC (sample 0), the trace ends with whole cycles.
  EXPECT_EQ(s.report.unplaced_frames, 0U);
  EXPECT_FALSE(s.report.dropped_partial_last_cycle);
  for (int k = 0; k < 20; ++k) {
    const auto j = static_cast<Eigen::Index>(k);
    EXPECT_EQ(s.t_ns[static_cast<std::size_t>(k)], kT0 + k * kPeriod);
    for (int d = 0; d < 6; ++d) {
      const auto& jc = cfg.joints[static_cast<std::size_t>(d)];
      const double rad = 2 * std::numbers::pi / jc.encoder_counts;
      EXPECT_DOUBLE_EQ(s.q_m(d, j), pos_of(d, k) * rad) << d << " " << k;
      EXPECT_DOUBLE_EQ(s.tau_act(d, j), act_of(d, k) * 1e-3 * jc.rated_torque_Nm);
      // The RPDO sent before SYNC k is the torque of sample k.
      EXPECT_DOUBLE_EQ(s.tau_cmd(d, j), cmd_of(d, k) * 1e-3 * jc.rated_torque_Nm);
      EXPECT_EQ(s.statusword(d, j), 0x1237);
      EXPECT_EQ(s.controlword(d, j), 0x000F);
      // Difference velocity: 37 counts per period (forward at sample 0, backward after).
      EXPECT_NEAR(s.qd_m(d, j), 37 * rad / 1e-3, 1e-9);
    }
    for (Eigen::Index i = 0; i < 3; ++i) {
      EXPECT_DOUBLE_EQ(s.f_S(i, j),
                       acc_of(k)[static_cast<std::size_t>(i)] * cfg.imu->accel_lsb_mps2);
      EXPECT_DOUBLE_EQ(s.w_S(i, j),
                       gyr_of(k)[static_cast<std::size_t>(i)] * cfg.imu->gyro_lsb_rad_s);
    }
    EXPECT_EQ(s.imu_counter[static_cast<std::size_t>(k)], k);
  }
  EXPECT_FALSE(s.qd_from_tpdo[0]);
  EXPECT_EQ(s.report.buses[2].max_sync_skew_ns, 40'000);
  EXPECT_EQ(s.report.period_min_ns, kPeriod);
  EXPECT_EQ(s.report.period_max_ns, kPeriod);
  EXPECT_GT(s.sync_line[0], 0U);
}

TEST(TraceSamples, VelocityFromTheDrivesTpdo2WhenItIsSent) {
  Synth syn;
  syn.velocity = true;
  const TraceSamples s = syn.decode();
  EXPECT_EQ(s.report.defective_samples, 0U) << summarize(s.report);
  for (int d = 0; d < 6; ++d) {
    EXPECT_TRUE(s.qd_from_tpdo[static_cast<std::size_t>(d)]);
    const double rad =
        2 * std::numbers::pi / syn.cfg.joints[static_cast<std::size_t>(d)].encoder_counts;
    EXPECT_DOUBLE_EQ(s.qd_m(d, 7), (300 * d + 7) * rad);
  }
  // A missing TPDO2 is then a defect of its own.
  syn.copies = [](int k, int d, Kind kind) { return k == 9 && d == 4 && kind == kTpdo2 ? 0 : 1; };
  const TraceSamples g = syn.decode();
  EXPECT_EQ(g.defects(4, 9), kMissingVelocity);
  EXPECT_TRUE(std::isnan(g.qd_m(4, 9)));
  EXPECT_EQ(g.report.devices[4].missing_velocity, 1U);
}

TEST(TraceSamples, PositionUnwrapsTheI32Counter) {
  Synth syn;
  syn.position = [](int d, int k) {
    const std::int64_t p = 2'147'483'000LL + 200LL * k;  // wraps at k ≈ 3.2
    return static_cast<std::int32_t>(static_cast<std::uint32_t>(p + d));
  };
  const TraceSamples s = syn.decode();
  const double rad = 2 * std::numbers::pi / syn.cfg.joints[0].encoder_counts;
  for (Eigen::Index k = 0; k < 20; ++k)
    EXPECT_NEAR(s.q_m(0, k), (2'147'483'000.0 + 200.0 * static_cast<double>(k)) * rad, 1e-6);
}

TEST(TraceSamples, MissingTpdoIsNaNFlaggedAndTheCropRefusesIt) {
  Synth syn;
  syn.copies = [](int k, int d, Kind kind) { return k == 5 && d == 2 && kind == kTpdo1 ? 0 : 1; };
  const TraceSamples s = syn.decode();
  EXPECT_EQ(s.defects(2, 5), kMissingFeedback);
  EXPECT_TRUE(std::isnan(s.q_m(2, 5)));
  EXPECT_TRUE(std::isnan(s.tau_act(2, 5)));
  EXPECT_EQ(s.statusword(2, 5), 0);
  EXPECT_FALSE(std::isnan(s.qd_m(2, 6)));  // the neighbour falls back to a forward difference
  EXPECT_EQ(s.report.devices[2].missing_feedback, 1U);
  EXPECT_EQ(s.report.defective_samples, 1U);
  ASSERT_EQ(s.report.issues.size(), 1U);
  EXPECT_EQ(s.report.issues[0].sample, 5U);
  // Outside the run it does not matter; inside it is refused with sample, node, time, line.
  EXPECT_EQ(crop_to_run(s, 6, 10).samples(), 10U);
  const std::string m = error_of([&] { (void)crop_to_run(s, 2, 10); });
  EXPECT_TRUE(has(m, "1 defective sample(s), at most 0 allowed")) << m;
  EXPECT_TRUE(has(m, "sample 5 (t = 1700000000.005000 s, line ")) << m;
  EXPECT_TRUE(has(m, "joint j3 (node 3 on can0): TPDO1 missing")) << m;
  CropOptions lenient;
  lenient.max_defective_samples = 1;
  EXPECT_EQ(crop_to_run(s, 2, 10, lenient).report.defective_samples, 1U);
  EXPECT_TRUE(has(summarize(s.report), "missing 1 TPDO1")) << summarize(s.report);
}

TEST(TraceSamples, InterpolationOfAnIsolatedGapIsExplicitAndCounted) {
  Synth syn;
  syn.copies = [](int k, int d, Kind kind) {
    if (k == 5 && d == 2 && kind == kTpdo1) return 0;
    if (k == 8 && d == 6 && kind == kImu1) return 0;
    if (k == 11 && d == 1 && kind == kRpdo) return 0;
    if ((k == 14 || k == 15) && d == 0 && kind == kTpdo1) return 0;  // not isolated
    return 1;
  };
  const TraceSamples s = syn.decode();
  CropOptions o;
  o.interpolate_isolated = true;
  const TraceSamples c = crop_to_run(s, 2, 10, o);  // samples 2..11
  EXPECT_EQ(c.report.interpolated, 3U);
  EXPECT_EQ(c.report.defective_samples, 0U);
  EXPECT_EQ(c.defects(2, 3), kInterpolated);
  const double rad = 2 * std::numbers::pi / syn.cfg.joints[2].encoder_counts;
  EXPECT_NEAR(c.q_m(2, 3), pos_of(2, 5) * rad, 1e-12);  // linear motion: the mean is exact
  EXPECT_NEAR(c.f_S(0, 6), acc_of(8)[0] * syn.cfg.imu->accel_lsb_mps2, 1e-12);
  EXPECT_EQ(c.imu_counter[6], 8);
  EXPECT_DOUBLE_EQ(c.tau_cmd(1, 9), s.tau_cmd(1, 10));  // a drive keeps its last target
  EXPECT_EQ(c.first_sample, 2U);
  // Two missing samples in a row are not repaired.
  const std::string m = error_of([&] { (void)crop_to_run(s, 12, 6, o); });
  EXPECT_TRUE(has(m, "2 defective sample(s)")) << m;
  EXPECT_TRUE(has(m, "sample 14")) << m;
}

TEST(TraceSamples, DuplicatesKeepTheFirstTpdoAndTheLastRpdo) {
  Synth syn;
  syn.copies = [](int k, int d, Kind kind) {
    return k == 4 && d == 3 && (kind == kTpdo1 || kind == kRpdo) ? 2 : 1;
  };
  const TraceSamples s = syn.decode();
  EXPECT_EQ(s.defects(3, 4), kDuplicate);
  EXPECT_EQ(s.report.devices[3].duplicated, 2U);
  EXPECT_EQ(s.report.devices[3].command_frames, 20U);
  EXPECT_EQ(s.report.defective_samples, 1U);
  const std::string m = error_of([&] { (void)crop_to_run(s, 0, 20); });
  EXPECT_TRUE(has(m, "joint j4 (node 4 on can1): duplicated frame in one cycle")) << m;
  EXPECT_TRUE(has(m, "line ")) << m;
}

TEST(TraceSamples, ImuCounterJumpIsReportedWithTheSkippedSamples) {
  Synth syn;
  syn.counter = [](int k) { return static_cast<std::uint16_t>(k < 10 ? k : k + 3); };
  const TraceSamples s = syn.decode();
  EXPECT_EQ(s.defects(kImuRow, 10), kCounterJump);
  EXPECT_EQ(s.report.devices[kImuRow].counter_jumps, 1U);
  EXPECT_EQ(s.report.devices[kImuRow].counter_skipped, 3U);
  const std::string m = error_of([&] { (void)crop_to_run(s, 0, 20); });
  EXPECT_TRUE(has(m, "IMU (node 20 on can2): sample counter jump (3 sample(s) skipped)")) << m;
  // A missing IMU frame is not a jump: the counter advanced by the samples in between.
  Synth gap;
  gap.copies = [](int k, int d, Kind kind) { return k == 6 && d == 6 && kind == kImu1 ? 0 : 1; };
  const TraceSamples g = gap.decode();
  EXPECT_EQ(g.defects(kImuRow, 6), kMissingFeedback);
  EXPECT_EQ(g.defects(kImuRow, 7), 0);
  EXPECT_TRUE(std::isnan(g.f_S(0, 6)));
  EXPECT_FALSE(std::isnan(g.w_S(0, 6)));
}

TEST(TraceSamples, SyncPeriodOffTheToleranceIsFlagged) {
  Synth syn;
  syn.sync_time = [](int k) { return kT0 + k * kPeriod + (k >= 12 ? 400'000 : 0); };
  const TraceSamples s = syn.decode();
  EXPECT_EQ(s.defects(kClockRow, 12), kPeriodOff);
  EXPECT_EQ(s.report.period_off, 1U);
  EXPECT_EQ(s.report.period_max_ns, 1'400'000);
  const std::string m = error_of([&] { (void)crop_to_run(s, 0, 20); });
  EXPECT_TRUE(has(m, "sample 12")) << m;
  EXPECT_TRUE(has(m, "SYNC: SYNC period off (period 1.4")) << m;
  TraceOptions wide;
  wide.period_tolerance = 0.5;
  EXPECT_EQ(syn.decode(wide).report.period_off, 0U);
}

// A slow-motion run (ilcan-rt --time-scale 10 against a simulator stepped per SYNC): SYNCs
// 10 ms of wall time apart with 2 ms of jitter, the buses' SYNCs up to 3 ms apart. Decoded as
// such, the samples are clean and still one control period (1 ms) apart; decoded as real
// time, every period is off and the other buses' SYNCs fall outside half a period.
TEST(TraceSamples, SlowMotionTraceIsJudgedAgainstTheScaledPeriod) {
  Synth syn;
  syn.sync_time = [](int k) { return kT0 + 10 * k * kPeriod + (k % 2 ? 2'000'000 : 0); };
  syn.bus_skew_ns = 1'500'000;
  TraceOptions slow;
  slow.time_scale = 10;
  const TraceSamples s = syn.decode(slow);
  EXPECT_EQ(s.report.defective_samples, 0U) << summarize(s.report);
  EXPECT_DOUBLE_EQ(s.period_s, 1e-3);
  EXPECT_EQ(s.report.period_min_ns, 8 * kPeriod);
  EXPECT_EQ(s.report.period_max_ns, 12 * kPeriod);
  EXPECT_EQ(s.report.period_off, 0U);
  EXPECT_EQ(s.q_m.cols(), 20);
  // As real time: the other buses' SYNCs 1.5 and 3 ms off match no sample (their devices then
  // seem never to answer); with them close, every period is off.
  EXPECT_TRUE(has(error_of([&] { (void)syn.decode(); }), "never sent their feedback"));
  Synth near = syn;
  near.bus_skew_ns = 20'000;
  EXPECT_EQ(near.decode(slow).report.defective_samples, 0U);
  EXPECT_EQ(near.decode().report.period_off, 19U);
  TraceOptions bad;
  bad.time_scale = 0;
  EXPECT_TRUE(has(error_of([&] { (void)syn.decode(bad); }), "time scale 0, expected >= 1"));
}

TEST(TraceSamples, SyncsOfTheOtherBusesJoinTheirCycleWithinHalfAPeriod) {
  Synth syn;
  syn.bus_skew_ns = -200'000;  // the IMU bus's SYNC 400 us first (the example capture: 261 us)
  EXPECT_EQ(syn.decode().report.defective_samples, 0U);
  syn.copies = [](int k, int b, Kind kind) { return k == 7 && b == 1 && kind == kSync ? 0 : 1; };
  const TraceSamples s = syn.decode();
  EXPECT_TRUE(s.defects(kClockRow, 7) & kMissingSync);
  EXPECT_EQ(s.report.buses[1].missing_syncs, 1U);
  // The TPDOs after SYNC 6 and SYNC 7 of can1 then land in sample 6: duplicates there,
  // missing in 7.
  EXPECT_EQ(s.defects(4, 6) & kDuplicate, kDuplicate);
  EXPECT_EQ(s.defects(4, 7) & kMissingFeedback, kMissingFeedback);
  const std::string m = error_of([&] { (void)crop_to_run(s, 0, 20); });
  EXPECT_TRUE(has(m, "sample 6")) << m;
}

// Issue 15, reproducer 8: a SYNC stamped near the end of int64 nanoseconds (9223372037 s and
// later saturate) made 2·skew overflow: undefined behaviour, which the sanitizer build
// (-fsanitize=undefined -fno-sanitize-recover) stops on with the old code; a Release build
// wrapped it negative and took a SYNC 7.4e18 ns away as within half a period.
TEST(TraceSamples, ASyncFarFromEveryClockSyncIsStrayEvenNearTheEndOfTime) {
  Synth syn;
  syn.bus_skew_ns = 3'700'000'000'000'000'000;  // can2's SYNCs 7.4e18 ns after the clock's
  try {
    const TraceSamples s = syn.decode();
    EXPECT_EQ(s.report.buses[2].stray_syncs, s.report.buses[2].syncs);
    EXPECT_GT(s.report.buses[2].syncs, 0U);
  } catch (const std::exception& e) {
    // A clear refusal is as good as a correct decode; a crash or a wrong map is not.
    EXPECT_TRUE(has(e.what(), "line") || has(e.what(), "SYNC")) << e.what();
  }
}

TEST(TraceSamples, FrameOfAnUnknownNodeIsAnErrorWithItsLine) {
  Synth syn;
  syn.extra.push_back(drivers::LogEntry::frame_entry(co::encode_drive_tpdo1(9, {0x1237, 0, 0}),
                                                     kT0 + 3 * kPeriod + 500'000, 0));
  const std::string m = error_of([&] { (void)syn.decode(); });
  EXPECT_TRUE(has(m, "frame 0x189 on can0 ('can0') is from node 9")) << m;
  EXPECT_TRUE(has(m, "does not have; nodes on can0: 1, 2, 3")) << m;
  EXPECT_TRUE(has(m, "line ")) << m;
  TraceOptions o;
  o.allow_unknown_nodes = true;
  const TraceSamples s = syn.decode(o);
  EXPECT_EQ(s.report.unknown_frames, 1U);
  EXPECT_EQ(s.report.defective_samples, 0U);
}

TEST(TraceSamples, ConfiguredNodeOnAnotherBusIsAnError) {
  Synth syn;
  syn.extra.push_back(drivers::LogEntry::frame_entry(co::encode_drive_tpdo1(5, {0x1237, 0, 0}),
                                                     kT0 + 3 * kPeriod + 500'000, 0));
  const std::string m = error_of([&] { (void)syn.decode(); });
  EXPECT_TRUE(has(m, "is from node 5, which configuration")) << m;
  EXPECT_TRUE(has(m, "puts on bus can1 (joint j5 (node 5 on can1))")) << m;
}

TEST(TraceSamples, ConfiguredDevicesThatNeverSpeakAreNamed) {
  Synth syn;
  syn.copies = [](int, int d, Kind kind) { return d == 5 && kind == kTpdo1 ? 0 : 1; };
  std::string m = error_of([&] { (void)syn.decode(); });
  EXPECT_TRUE(has(m, "joint j6 (node 6 on can1): no TPDO1 (0x186)")) << m;
  syn.copies = [](int, int d, Kind kind) {
    return d == 6 && (kind == kImu1 || kind == kImu2) ? 0 : 1;
  };
  m = error_of([&] { (void)syn.decode(); });
  EXPECT_TRUE(has(m, "IMU (node 20 on can2): no TPDO1 (0x194)")) << m;
  EXPECT_TRUE(has(m, "missing IMU frames")) << m;
}

TEST(TraceSamples, InterfaceNamesOfAnotherSetupNeedTheBusMap) {
  Synth syn;
  syn.names = {"vcan0", "vcan1", "vcan2"};
  std::string m = error_of([&] { (void)syn.decode(); });
  EXPECT_TRUE(has(m, "none of the interfaces of configuration")) << m;
  EXPECT_TRUE(has(m, "'can0' (bus can0)")) << m;
  EXPECT_TRUE(has(m, "which has vcan0, vcan1, vcan2")) << m;
  TraceOptions o;
  o.bus_interfaces = {"vcan0", "vcan1", "vcan2"};
  const TraceSamples s = syn.decode(o);
  EXPECT_EQ(s.samples(), 20U);
  EXPECT_EQ(s.report.defective_samples, 0U);
  EXPECT_EQ(s.report.buses[1].interface, "vcan1");
  // One bus missing is named on its own.
  syn.names = {"vcan0", "vcan1", "vcan7"};
  m = error_of([&] { (void)syn.decode(o); });
  EXPECT_TRUE(has(m, "'vcan2' (bus can2) not in the trace")) << m;
  o.bus_interfaces = {"vcan0"};
  m = error_of([&] { (void)syn.decode(o); });
  EXPECT_TRUE(has(m, "1 interface name(s) given for the 3 bus(es)")) << m;
}

TEST(TraceSamples, TraceCutMidCycleDropsTheCycleOrIsRefused) {
  Synth syn;
  const std::size_t whole = syn.log().entries.size();
  syn.cut_after = static_cast<int>(whole) - 4;  // the last cycle loses its last TPDOs
  const TraceSamples s = syn.decode();
  EXPECT_EQ(s.samples(), 19U);
  EXPECT_TRUE(s.report.dropped_partial_last_cycle);
  EXPECT_EQ(s.report.defective_samples, 0U) << summarize(s.report);
  TraceOptions strict;
  strict.drop_partial_last_cycle = false;
  std::string m = error_of([&] { (void)syn.decode(strict); });
  EXPECT_TRUE(has(m, "trace ends mid-cycle: sample 19 (t = 1700000000.019000 s, line ")) << m;
  EXPECT_TRUE(has(m, "truncated capture")) << m;
  // A run that needs the lost samples names the truncation.
  m = error_of([&] { (void)crop_to_run(s, 5, 15); });
  EXPECT_TRUE(has(m, "needs samples up to 19, the trace has 19")) << m;
  EXPECT_TRUE(has(m, "truncated")) << m;
}

TEST(TraceSamples, MalformedPdoIsADefectNotAValue) {
  Synth syn;
  drivers::CanFrame shortf = co::encode_drive_tpdo1(1, {0x1237, 5, 5});
  shortf.len = 6;
  syn.copies = [](int k, int d, Kind kind) { return k == 3 && d == 0 && kind == kTpdo1 ? 0 : 1; };
  syn.extra.push_back(drivers::LogEntry::frame_entry(shortf, kT0 + 3 * kPeriod + 100'000, 0));
  const TraceSamples s = syn.decode();
  EXPECT_EQ(s.defects(0, 3), kMalformed);
  EXPECT_TRUE(std::isnan(s.q_m(0, 3)));
  EXPECT_EQ(s.report.devices[0].malformed, 1U);
  const std::string m = error_of([&] { (void)crop_to_run(s, 0, 10); });
  EXPECT_TRUE(has(m, "PDO of the wrong length (frame 0x181)")) << m;
}

TEST(TraceSamples, NoSyncOnTheClockBusIsNotACycleTrace) {
  Synth syn;
  syn.copies = [](int, int b, Kind kind) { return b == 0 && kind == kSync ? 0 : 1; };
  const std::string m = error_of([&] { (void)syn.decode(); });
  EXPECT_TRUE(has(m, "no SYNC (0x080) on can0 ('can0'), the cycle clock")) << m;
}

TEST(TraceSamples, FirstEnabledSampleAndTheEnabledRun) {
  Synth syn;
  syn.statusword = [](int d, int k) -> std::uint16_t {
    if (k < 3 + d % 2) return 0x0233;  // switched on
    if (k >= 16) return 0x0217;        // quick stop active
    return 0x1237;
  };
  const TraceSamples s = syn.decode();
  EXPECT_EQ(first_enabled_sample(s), 4U);
  const SampleRange r = enabled_run(s);
  EXPECT_EQ(r.first, 4U);
  EXPECT_EQ(r.count, 12U);
  const TraceSamples c = crop_to_run(s, r.first, r.count);
  EXPECT_EQ(c.samples(), 12U);
  EXPECT_EQ(c.t_ns[0], kT0 + 4 * kPeriod);
  EXPECT_DOUBLE_EQ(c.time_s(11), 11e-3);
  EXPECT_TRUE(operation_enabled(c.statusword(5, 11)));
  Synth never;
  never.statusword = [](int, int) -> std::uint16_t { return 0x0250; };
  const TraceSamples n = never.decode();
  EXPECT_EQ(first_enabled_sample(n), n.samples());
  EXPECT_EQ(enabled_run(n).count, 0U);
}

TEST(TraceSamples, DropCountsAndErrorFramesAreCountedAndOtherTrafficIgnored) {
  Synth syn;
  syn.extra.push_back(drivers::LogEntry::drop_entry(3, 3, 1));
  syn.extra.back().set_t_ns(kT0 + 2 * kPeriod + 700'000);
  syn.extra.push_back(drivers::LogEntry::frame_entry(
      drivers::CanFrame{.id = 0x40, .len = 8, .flags = drivers::kError}, kT0 + 600'000, 1));
  syn.extra.push_back(drivers::LogEntry::frame_entry(
      drivers::CanFrame{.id = co::heartbeat_id(4), .len = 1, .data = {5}}, kT0 + 650'000, 1));
  syn.extra.push_back(drivers::LogEntry::frame_entry(
      drivers::CanFrame{.id = 0x18FF0123, .len = 2, .flags = drivers::kExtended}, kT0 + 660'000,
      1));
  const TraceSamples s = syn.decode();
  EXPECT_EQ(s.report.dropped_frames, 3U);
  EXPECT_EQ(s.report.dropcount_lines, 1U);
  EXPECT_EQ(s.report.buses[1].error_frames, 1U);
  EXPECT_EQ(s.report.other_frames, 2U);
  EXPECT_EQ(s.report.defective_samples, 0U);
  EXPECT_TRUE(has(summarize(s.report), "3 frame(s) dropped")) << summarize(s.report);
}

// The small bad traces under tests/data/traces, read from files: line numbers are the file's.
TEST(TraceSamples, BadTraceFilesAreRefusedWithTheirLine) {
  const std::string dir = std::string(ILCAN_SOURCE_DIR) + "/tests/data/traces/";
  const auto& cfg = default_config();
  const TraceSamples good = read_trace(cfg, dir + "good.log");
  EXPECT_EQ(good.samples(), 3U);
  EXPECT_EQ(good.report.defective_samples, 0U) << summarize(good.report);
  EXPECT_EQ(good.report.source, dir + "good.log");
  std::string m = error_of([&] { (void)read_trace(cfg, dir + "unknown-node.log"); });
  EXPECT_TRUE(has(m, "line 36 (t = 1700000000.001420 s): frame 0x18A on can0")) << m;
  m = error_of([&] { (void)read_trace(cfg, dir + "missing-tpdo.log"); });
  EXPECT_EQ(m, "(no exception)");
  const TraceSamples miss = read_trace(cfg, dir + "missing-tpdo.log");
  m = error_of([&] { (void)crop_to_run(miss, 0, miss.samples()); });
  EXPECT_TRUE(has(m,
                  "sample 1 (t = 1700000000.001000 s, line 25): joint j5 (node 5 on can1): "
                  "TPDO1 missing"))
      << m;
  TraceOptions strict;
  strict.drop_partial_last_cycle = false;
  m = error_of([&] { (void)read_trace(cfg, dir + "truncated.log", strict); });
  EXPECT_TRUE(has(m, "trace ends mid-cycle: sample 2")) << m;
  EXPECT_TRUE(has(m, "before the trace ends at line 49")) << m;
  m = error_of([&] { (void)read_trace(cfg, dir + "vcan-names.log"); });
  EXPECT_TRUE(has(m, "which has vcan0, vcan1, vcan2")) << m;
  TraceOptions map;
  map.bus_interfaces = {"vcan0", "vcan1", "vcan2"};
  EXPECT_EQ(read_trace(cfg, dir + "vcan-names.log", map).samples(), 3U);
  m = error_of([&] { (void)read_trace(cfg, dir + "no-such-file.log"); });
  EXPECT_TRUE(has(m, "no-such-file.log: cannot open")) << m;
}

// The real candump capture that ships with the project (scripts/capture-example.sh).
TEST(TraceSamples, ExampleCaptureOfRealCandump) {
  const auto& cfg = default_config();
  const TraceSamples s =
      read_trace(cfg, std::string(ILCAN_SOURCE_DIR) + "/examples/robot-1khz.log");
  EXPECT_GT(s.samples(), 500U) << summarize(s.report);
  EXPECT_EQ(s.report.unknown_frames, 0U);
  EXPECT_EQ(s.report.foreign_frames, 0U);
  for (const auto& b : s.report.buses) {
    EXPECT_EQ(b.missing_syncs, 0U) << b.name;
    EXPECT_EQ(b.stray_syncs, 0U) << b.name;
  }
  const SampleRange run = enabled_run(s);
  ASSERT_GT(run.count, 100U) << summarize(s.report);
  const TraceSamples c = crop_to_run(s, run.first, run.count);  // no gap in the enabled run
  EXPECT_EQ(c.report.defective_samples, 0U);
  EXPECT_TRUE(c.q_m.allFinite());
  EXPECT_TRUE(c.f_S.allFinite());
  std::printf("example capture:\n%s", summarize(s.report).c_str());
}

// The real devices: six emulated CiA 402 drives and the IMU booted over SDO, enabled by
// CiA 402 masters and driven in lockstep with RPDO1 + SYNC per cycle as rt::BusExchange does;
// every frame the controller port saw (its own echoed) is the trace.
TEST(TraceSamples, LockstepRunOfTheEmulatedDevices) {
  const auto& cfg = default_config();
  sim::DeviceRig rig(cfg);
  co::SdoRunner runner(rig.controller(),
                       co::sim_clock(rig.network(), [&](std::int64_t) { rig.step_devices(); }));
  std::vector<drivers::LogEntry> trace;
  trace.reserve(100'000);
  for (std::size_t j = 0; j < 6; ++j) {
    const auto& jc = cfg.joints[j];
    co::DriveBootConfig b;
    b.iface = cfg.bus_index(jc.bus);
    b.node = jc.node;
    b.reset = co::BootReset::kResetCommunication;
    b.velocity_tpdo = j % 2 == 1;  // half the drives send TPDO2 velocity
    b.max_torque_permille = 3000;
    (void)co::boot_drive(runner, b);
  }
  co::ImuBootConfig ib;
  ib.iface = cfg.bus_index(cfg.imu->bus);
  ib.node = cfg.imu->node;
  ib.reset = co::BootReset::kResetCommunication;
  co::boot_imu(runner, ib);
  for (std::size_t b = 0; b < cfg.buses.size(); ++b) runner.send_nmt(b, co::NmtCommand::kStart, 0);

  std::array<co::Cia402Master, 6> master{};
  for (auto& mj : master) mj.enable();
  std::array<std::uint16_t, 6> sw{};
  std::vector<drivers::RxFrame> rx(256);
  std::vector<std::array<std::int16_t, 6>> sent;  // torque sent before each SYNC
  std::int64_t t = rig.network().now_ns();
  constexpr int kCycles = 1500;
  int enabled_at = -1;
  for (int k = 0; k < kCycles; ++k) {
    t += kPeriod;
    rig.run_until(t);
    for (std::size_t n = rig.controller().receive(rx); n > 0; n = rig.controller().receive(rx))
      for (std::size_t i = 0; i < n; ++i) {
        const drivers::RxFrame& f = rx[i];
        trace.push_back(drivers::LogEntry::frame_entry(f.frame, kT0 + f.t_ns, f.iface));
        const std::uint32_t id = f.frame.id;
        if (id >= 0x181 && id <= 0x186 && !f.tx_echo) {
          co::DriveTpdo1 p;
          if (co::decode_drive_tpdo1(f.frame, p) == co::PdoStatus::kOk)
            sw[id - 0x181] = p.statusword;
        }
      }
    bool all_on = true;
    std::array<std::int16_t, 6> tq{};
    std::array<std::uint16_t, 6> cw{};
    for (std::size_t j = 0; j < 6; ++j) {
      cw[j] = master[j].step(sw[j]);
      all_on = all_on && master[j].target_reached();
    }
    if (all_on && enabled_at < 0) enabled_at = k;
    for (std::size_t j = 0; j < 6; ++j) {
      tq[j] = all_on
                  ? static_cast<std::int16_t>(50 + 40 * std::sin(0.01 * k + static_cast<double>(j)))
                  : 0;
      const drivers::CanFrame f = co::encode_drive_rpdo1(cfg.joints[j].node, {cw[j], tq[j]});
      (void)rig.controller().send(cfg.bus_index(cfg.joints[j].bus), std::span(&f, 1));
    }
    sent.push_back(tq);
    const drivers::CanFrame sync{.id = co::kSyncId};
    for (std::size_t b = 0; b < cfg.buses.size(); ++b)
      (void)rig.controller().send(b, std::span(&sync, 1));
  }
  ASSERT_GE(enabled_at, 0);
  drivers::CandumpLog log;
  for (const auto& b : cfg.buses) log.interfaces.push_back(b.interface);
  log.entries = trace;
  // Through the candump text, as a file would be.
  const std::string text = drivers::format_candump(log);
  const drivers::CandumpLog back = drivers::parse_candump(text, "lockstep.log");
  const TraceSamples s = decode_trace(cfg, back, {}, entry_lines(text, back.entries.size()));
  // The controller logs what it receives (its own frames echoed), so the last SYNC it sent is
  // not in the trace: kCycles - 1 whole cycles.
  EXPECT_EQ(s.samples(), static_cast<std::size_t>(kCycles - 1)) << summarize(s.report);
  EXPECT_FALSE(s.report.dropped_partial_last_cycle);
  const SampleRange run = enabled_run(s);
  ASSERT_GT(run.count, 1000U) << summarize(s.report);
  const TraceSamples c = crop_to_run(s, run.first, run.count);
  EXPECT_EQ(c.report.defective_samples, 0U) << summarize(s.report);
  for (Eigen::Index k = 1; k < static_cast<Eigen::Index>(c.samples()); ++k) {
    const std::size_t j = c.first_sample + static_cast<std::size_t>(k);
    for (int d = 0; d < 6; ++d) {
      const double scale = 1e-3 * cfg.joints[static_cast<std::size_t>(d)].rated_torque_Nm;
      // tau_cmd(j) is what was sent before SYNC j; the drive reports it one SYNC later.
      ASSERT_DOUBLE_EQ(c.tau_cmd(d, k), sent[j][static_cast<std::size_t>(d)] * scale) << j;
      ASSERT_DOUBLE_EQ(c.tau_act(d, k), c.tau_cmd(d, k - 1)) << "joint " << d << " sample " << j;
    }
  }
  for (int d = 0; d < 6; ++d) EXPECT_EQ(c.qd_from_tpdo[static_cast<std::size_t>(d)], d % 2 == 1);
  // The motors turned forward under the positive torque; velocities agree with the positions.
  const Eigen::Index last = static_cast<Eigen::Index>(c.samples()) - 1;
  for (int d = 0; d < 6; ++d) {
    EXPECT_GT(c.q_m(d, last), c.q_m(d, 0)) << d;
    const double mean_v = (c.q_m(d, last) - c.q_m(d, 0)) / (static_cast<double>(last) * 1e-3);
    EXPECT_NEAR(c.qd_m.row(d).segment(1, last).mean(), mean_v, 0.02 * std::abs(mean_v) + 1e-3) << d;
  }
  EXPECT_TRUE(c.f_S.allFinite());
  EXPECT_TRUE(c.w_S.allFinite());
  EXPECT_EQ(s.report.devices[kImuRow].counter_jumps, 0U);
  // The IMU sees gravity: |f_S| ≈ 9.81 m/s² at rest or slow motion.
  EXPECT_NEAR(c.f_S.col(0).norm(), 9.81, 1.0);
}

// Decoding speed of a 10 s trace (10 000 cycles, 20 frames each): printed, not asserted
// (STYLE.md: benchmarks, not timing assertions).
TEST(TraceSamples, TenSecondTraceDecodeTime) {
  Synth syn;
  syn.cycles = 10'000;
  const drivers::CandumpLog log = syn.log();
  const auto t0 = std::chrono::steady_clock::now();
  const TraceSamples s = decode_trace(syn.cfg, log);
  const auto t1 = std::chrono::steady_clock::now();
  EXPECT_EQ(s.samples(), 10'000U);
  EXPECT_EQ(s.report.defective_samples, 0U);
  const std::string path = std::string(ILCAN_BINARY_DIR) + "/trace-samples-10s.log";
  {
    drivers::CandumpWriter w(path);
    for (const auto& e : log.entries) w.write(e, log.interfaces[e.iface]);
    w.close();
  }
  const auto t2 = std::chrono::steady_clock::now();
  const TraceSamples f = read_trace(syn.cfg, path);
  const auto t3 = std::chrono::steady_clock::now();
  const drivers::CandumpLog parsed = drivers::read_candump_file(path);
  const auto t4 = std::chrono::steady_clock::now();
  EXPECT_EQ(f.samples(), 10'000U);
  EXPECT_EQ(parsed.entries.size(), log.entries.size());
  auto ms = [](auto a, auto b) { return std::chrono::duration<double, std::milli>(b - a).count(); };
  std::printf(
      "10 s trace, %zu entries: decode_trace %.1f ms; read_trace (file: read, parse, lines, "
      "decode) %.1f ms; read_candump_file alone %.1f ms\n",
      log.entries.size(), ms(t0, t1), ms(t2, t3), ms(t3, t4));
}
