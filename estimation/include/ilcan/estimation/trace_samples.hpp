// From trace to samples: a candump trace of one run (the controller's own log, which holds its
// TX frames too, or an external `candump -l` of the same buses) and the robot configuration
// become ONE sample grid at the control period, indexed by SYNC (ARCHITECTURE.md: "time series
// are columns of one sample grid at the control period").
//
// The cycle on the bus (rt/src/bus_exchange.cpp, sim/canopen_device.hpp, CiA 301 §7.3.2 sync
// transmission type 1): the controller sends each drive's RPDO1 (controlword, target torque),
// then a SYNC on every bus; at SYNC k every device samples and sends its TPDOs, then applies
// the latest RPDO received before SYNC k. The frame → sample rule implemented here:
//
//   clock      SYNC k on the clock bus (the bus of joint 1, else the first configured bus) is
//              sample j = k (the k-th SYNC of the trace on that bus, from 0); t_ns[j] is its
//              timestamp. SYNC k of another bus belongs to the sample whose clock SYNC is
//              nearest, if it lies within half a control period of it.
//   feedback   a drive TPDO1/TPDO2 or IMU TPDO1/TPDO2 on bus b belongs to the sample of the
//              last SYNC on bus b before it, in file order: it carries the state at SYNC j.
//              q_m, qd_m (TPDO2), tau_act, statusword, f_S, w_S of sample j come from these.
//   command    a drive RPDO1 on bus b belongs to the sample of the first SYNC on bus b after
//              it: it was sent before SYNC j and the drive applies it at SYNC j, so tau_cmd(j)
//              is the torque acting from SYNC j to SYNC j+1. Of two RPDO1 before one SYNC the
//              drive applies the latest, so the last one is kept (and the sample flagged).
//   lag        torque actual 0x6077 is sampled before the RPDO is applied, so in steady state
//              tau_act(j) = tau_cmd(j−1) (the emulated drives do exactly this).
//   before / after   TPDOs before the first SYNC of their bus and RPDOs after the last one have
//              no sample; they are counted in the report (TraceReport::unplaced_frames).
//
// Nothing is interpolated or held silently: a value whose frame is missing is NaN (statusword
// 0), and every defect is flagged per sample and device in TraceSamples::defects, counted per
// device in the report and (the first TraceOptions::max_issues of them) listed with the line of
// the log. decode_trace() throws TraceError only when the trace does not fit the configuration
// (interfaces, node ids, no SYNC, a configured device that never speaks). Gaps are judged where
// they matter: crop_to_run() refuses a run with more defective samples than allowed, naming the
// first one (sample index, device, node, time, line); it can, when asked, repair isolated
// single-sample gaps, which it then flags kInterpolated and counts.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "ilcan/config/robot_config.hpp"
#include "ilcan/drivers/candump_log.hpp"
#include "ilcan/model/joint_trajectory.hpp"

namespace ilcan::estimation {

//! Rows of TraceSamples::defects: joints 0..5, then the IMU, then the cycle clock.
inline constexpr int kImuRow = model::kJoints;        //!< row of the IMU
inline constexpr int kClockRow = model::kJoints + 1;  //!< row of SYNC / timing defects
inline constexpr int kDefectRows = model::kJoints + 2;

//! Defect bits of one device in one sample (TraceSamples::defects).
enum Defect : std::uint16_t {
  kMissingFeedback = 0x0001,  //!< drive TPDO1 / IMU TPDO1 (accelerometer) missing
  kMissingVelocity = 0x0002,  //!< drive TPDO2 (when the drive sends it) / IMU TPDO2 missing
  kMissingCommand = 0x0004,   //!< drive RPDO1 missing before this SYNC
  kDuplicate = 0x0008,        //!< two TPDOs (or RPDO1s) of one kind of this node in the cycle
  kCounterJump = 0x0010,      //!< IMU sample counter did not advance by one (or TPDO1 ≠ TPDO2)
  kMalformed = 0x0020,        //!< a PDO of the wrong length (the value is missing)
  kMissingSync = 0x0040,      //!< clock row: a configured bus has no SYNC for this sample
  kPeriodOff = 0x0080,        //!< clock row: SYNC period differs from the control period by
                              //!< more than TraceOptions::period_tolerance
  kStraySync = 0x0100,        //!< clock row: a SYNC of another bus matched no clock SYNC near
                              //!< this sample (or two matched it)
  kInterpolated = 0x0200,     //!< values repaired by crop_to_run (CropOptions::interpolate)
};
//! Bits that make a sample defective (everything but kInterpolated).
inline constexpr std::uint16_t kDefectMask = 0x01FF;
//! Human-readable names of the bits set in d ("TPDO1 missing, duplicate frame").
[[nodiscard]] std::string describe_defects(std::uint16_t d, bool imu);

//! One defect, with where it was seen.
struct TraceIssue {
  std::size_t sample = 0;    //!< sample index in the decoded trace (not the cropped run)
  int row = 0;               //!< defect row: joint 0..5, kImuRow, kClockRow
  std::uint16_t defect = 0;  //!< one Defect bit
  std::int64_t t_ns = 0;     //!< time of the offending frame, or of the sample's SYNC [ns]
  std::size_t line = 0;      //!< line of the log (1-based; 0: unknown — then entry is set)
  std::size_t entry = 0;     //!< index into the entries (0-based)
  std::uint32_t id = 0;      //!< CAN id of the offending frame (0x080 for SYNC defects)
  std::int64_t value = 0;    //!< IMU: samples skipped; period: the period [ns]; else 0
};

//! Counts of one device (a joint's drive or the IMU) over the whole decoded trace.
struct DeviceCounts {
  std::string name;                  //!< joint name ("j1") or "IMU"
  std::uint8_t node = 0;             //!< CANopen node id
  std::string bus;                   //!< configured bus name
  std::size_t feedback_frames = 0;   //!< TPDO1 frames placed in a sample
  std::size_t velocity_frames = 0;   //!< TPDO2 frames placed in a sample
  std::size_t command_frames = 0;    //!< RPDO1 frames placed in a sample (drives)
  std::size_t missing_feedback = 0;  //!< samples without TPDO1
  std::size_t missing_velocity = 0;  //!< samples without TPDO2 (when it is sent at all)
  std::size_t missing_command = 0;   //!< samples without RPDO1 (drives)
  std::size_t duplicated = 0;        //!< surplus frames in a sample
  std::size_t malformed = 0;         //!< PDOs of the wrong length
  std::size_t counter_jumps = 0;     //!< IMU: counter steps other than +1
  std::size_t counter_skipped = 0;   //!< IMU: samples the counter says were skipped
  bool has_velocity_tpdo = false;    //!< TPDO2 seen at least once (then it is expected)
};

//! Counts of one configured bus.
struct BusCounts {
  std::string name;                   //!< configured bus name
  std::string interface;              //!< interface name in the log
  std::size_t frames = 0;             //!< frame entries on it
  std::size_t syncs = 0;              //!< SYNC frames
  std::size_t missing_syncs = 0;      //!< samples without a SYNC on this bus
  std::size_t stray_syncs = 0;        //!< SYNCs that matched no sample (or a second time)
  std::size_t error_frames = 0;       //!< error frames (counted, otherwise ignored)
  std::int64_t max_sync_skew_ns = 0;  //!< largest |t_SYNC − t_clock| of this bus [ns]
};

//! What decoding found. Counts cover the whole decoded trace.
struct TraceReport {
  std::string source;                                    //!< log name (file path or "<memory>")
  std::size_t entries = 0;                               //!< log entries read
  std::size_t samples = 0;                               //!< samples decoded
  std::array<DeviceCounts, model::kJoints + 1> devices;  //!< joints 0..5, then the IMU
  bool has_imu = false;                                  //!< the configuration has an IMU
  std::vector<BusCounts> buses;                          //!< per configured bus
  std::int64_t period_min_ns = 0;           //!< smallest clock SYNC period [ns] (0: < 2 samples)
  std::int64_t period_max_ns = 0;           //!< largest clock SYNC period [ns]
  std::size_t period_off = 0;               //!< periods outside the tolerance
  std::size_t defective_samples = 0;        //!< samples with any kDefectMask bit
  std::size_t dropped_frames = 0;           //!< frames the capture lost (DROPCOUNT lines)
  std::size_t dropcount_lines = 0;          //!< DROPCOUNT lines
  std::size_t unknown_frames = 0;           //!< frames of no configured node (when allowed)
  std::size_t foreign_frames = 0;           //!< frames on interfaces no configured bus uses
  std::size_t other_frames = 0;             //!< NMT, heartbeat, EMCY, SDO, 29-bit ids: ignored
  std::size_t unplaced_frames = 0;          //!< PDOs before the first / after the last SYNC
  bool dropped_partial_last_cycle = false;  //!< the trace ended mid-cycle; that cycle dropped
  std::size_t interpolated = 0;             //!< values repaired by crop_to_run (device·samples)
  std::vector<TraceIssue> issues;           //!< the first TraceOptions::max_issues defects
  std::size_t issues_total = 0;             //!< all defects (issues may hold fewer)
};

//! How to decode.
struct TraceOptions {
  //! Interface name in the log of each configured bus, in configuration order (`--bus
  //! vcan0,vcan1,vcan2`); empty: the configured BusConfig::interface names.
  std::vector<std::string> bus_interfaces;
  //! Largest |SYNC period − control period| before a period is flagged, as a fraction of the
  //! control period (SYNC jitter has a floor of one frame time ≈ 0.13 ms at 1 Mbit/s).
  double period_tolerance = 0.25;
  //! The trace was run in slow motion (`ilcan-rt --time-scale K` against `ilcan sim`, whose
  //! plant steps one control period per SYNC): its SYNCs are about K control periods of wall
  //! time apart, and their spacing means nothing to the plant, so the SYNC period is not judged
  //! (no kPeriodOff; the report still has its min/max); the SYNCs of the other buses join a
  //! sample within K·T/2. The samples stay one control period T apart. 1: real time.
  std::uint32_t time_scale = 1;
  //! Frames of a CANopen node id the configuration does not have on that bus: false throws
  //! TraceError, true counts them in TraceReport::unknown_frames.
  bool allow_unknown_nodes = false;
  //! true: a last cycle that misses frames present in the cycle before is dropped and
  //! reported (TraceReport::dropped_partial_last_cycle) — what a controller that stops after its
  //! last SYNC, or a candump stopped with Ctrl-C, leaves; false: such a trace throws.
  bool drop_partial_last_cycle = true;
  std::size_t max_issues = 1000;  //!< defects listed in TraceReport::issues
};

//! A trace that does not fit the configuration, or a run with too many gaps.
class TraceError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

//! The decoded trace: column j of every series is sample j (the j-th SYNC on the clock bus).
struct TraceSamples {
  double period_s = 0;                 //!< control period of the configuration [s]
  std::size_t first_sample = 0;        //!< index of column 0 in the decoded trace (crop offset)
  std::vector<std::int64_t> t_ns;      //!< clock SYNC time of each sample [ns since the epoch]
  std::vector<std::size_t> sync_line;  //!< log line of each clock SYNC (1-based; 0: unknown)
  model::JointSeries q_m;      //!< motor position at SYNC j [rad, motor side], unwrapped I32
  model::JointSeries qd_m;     //!< motor velocity [rad/s]: TPDO2, else backward difference
  model::JointSeries tau_cmd;  //!< target torque acting from SYNC j to j+1 [Nm, motor]
  model::JointSeries tau_act;  //!< torque actual at SYNC j [Nm, motor]
  Eigen::Matrix<std::uint16_t, model::kJoints, Eigen::Dynamic> statusword;   //!< 0x6041; 0: none
  Eigen::Matrix<std::uint16_t, model::kJoints, Eigen::Dynamic> controlword;  //!< 0x6040; 0: none
  model::PointSeries f_S;                  //!< IMU specific force in the sensor frame S [m/s^2]
  model::PointSeries w_S;                  //!< IMU angular rate in S [rad/s]
  std::vector<std::uint16_t> imu_counter;  //!< IMU sample counter (TPDO1) of each sample
  //! Defect bits (Defect) per row (joint 0..5, kImuRow, kClockRow) and sample.
  Eigen::Matrix<std::uint16_t, kDefectRows, Eigen::Dynamic> defects;
  std::vector<bool> qd_from_tpdo;  //!< per joint: qd_m is the drive's TPDO2 (else difference)
  TraceReport report;              //!< counts, period statistics, the first issues

  [[nodiscard]] std::size_t samples() const noexcept { return t_ns.size(); }
  //! Time of sample j since sample 0 of this object [s].
  [[nodiscard]] double time_s(std::size_t j) const noexcept {
    return 1e-9 * static_cast<double>(t_ns[j] - t_ns[0]);
  }
};

//! Decodes a parsed log. `lines` optionally gives the 1-based line of each entry (read_trace
//! fills it); messages otherwise name the entry index. See the file comment for the rule.
//! @throws std::invalid_argument when the configuration has not 6 joints or bus_interfaces
//! has not one name per configured bus or `lines` has not one per entry; TraceError when no
//! configured interface is in the log or one is missing, the clock bus has no SYNC, a frame
//! comes from a node id the configuration does not have on that bus (unless allowed), a
//! configured drive or the IMU never sends its TPDO1, or the trace ends mid-cycle and
//! opts.drop_partial_last_cycle is false.
[[nodiscard]] TraceSamples decode_trace(const config::RobotConfig& cfg,
                                        const drivers::CandumpLog& log,
                                        const TraceOptions& opts = {},
                                        std::span<const std::size_t> lines = {});

//! Reads a candump file (line numbers known) and decodes it.
//! @throws std::runtime_error when it cannot be read, drivers::CandumpError on a malformed
//! line, and what decode_trace() throws.
[[nodiscard]] TraceSamples read_trace(const config::RobotConfig& cfg, const std::string& path,
                                      const TraceOptions& opts = {});

//! 1-based line of each entry of a log text parsed with parse_candump (skip_bad off): every
//! line that starts with '(' or "DROPCOUNT" is one entry. Empty when the count differs.
[[nodiscard]] std::vector<std::size_t> entry_lines(std::string_view text,
                                                   std::size_t expected_entries);

//! True when a CiA 402 statusword says "operation enabled" ((sw & 0x6F) == 0x27).
[[nodiscard]] constexpr bool operation_enabled(std::uint16_t sw) noexcept {
  return (sw & 0x6FU) == 0x27U;
}

//! First sample where every drive reports operation enabled; samples() when there is none.
[[nodiscard]] std::size_t first_enabled_sample(const TraceSamples& s);

//! The enabled run: from first_enabled_sample() while every drive stays operation enabled.
struct SampleRange {
  std::size_t first = 0;  //!< first sample
  std::size_t count = 0;  //!< number of samples (0: no enabled sample)
};
[[nodiscard]] SampleRange enabled_run(const TraceSamples& s);

//! How crop_to_run judges gaps.
struct CropOptions {
  //! Most samples with a defect (any row) allowed inside the run; more throws.
  std::size_t max_defective_samples = 0;
  //! Repair a sample whose only defects are missing / malformed feedback or command of a
  //! device, when that device is clean in the samples before and after: position, velocity,
  //! torque actual and IMU values become the mean of the neighbours, the statusword the previous
  //! one; a missing command holds the previous one (a drive without a new RPDO keeps its
  //! target); flagged kInterpolated (instead of the defect) and counted in
  //! TraceReport::interpolated. Repaired samples do not count as defective.
  bool interpolate_isolated = false;
};

//! Samples [first, first + count) of s as their own TraceSamples (first_sample, defects and
//! issues kept; report counts are those of the whole trace, defective_samples of the run).
//! @throws TraceError naming the first defective sample (index, device, node, bus, time,
//! line) when the run has more than opts.max_defective_samples of them; naming the end of the
//! trace when the run does not fit in it (a truncated trace).
[[nodiscard]] TraceSamples crop_to_run(const TraceSamples& s, std::size_t first, std::size_t count,
                                       const CropOptions& opts = {});

//! A multi-line summary: samples, period min/max, per device the frames and defects, per bus
//! the SYNCs, drops, the first few issues.
[[nodiscard]] std::string summarize(const TraceReport& r);

}  // namespace ilcan::estimation
