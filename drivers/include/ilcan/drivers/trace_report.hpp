// What a CAN engineer looks for in a CANopen trace, read passively (no device is asked
// anything) — the analysis behind `ilcan trace report`: per device the CiA 402 state timeline
// (statusword from TPDO1 and SDO upload replies of 0x6041), every EMCY with its CiA 301/402
// text, heartbeat health (state changes, gaps against the 0x1017 producer time the master
// wrote by SDO, else the median period); NMT commands and signs of a second master; per bus
// the SYNC period jitter, SYNC -> TPDO1 latency per drive, RPDO coherence (every drive's
// setpoint of a cycle inside one SYNC window; split cycles flagged), bus load per window and
// error frames.
//
// Streamed: TraceReportBuilder::add() every batch stream_trace_file hands on, then finish()
// gives a TraceReport, a plain struct of every figure the report prints (the app only formats
// it). It knows nothing of robots: named devices on numbered buses, classified by the one
// frame vocabulary (FrameDirectory; rt::make_trace_report_setup builds both from a robot
// configuration). Memory per distinct interval value, not per frame (ValueHistogram), unless
// TraceReportSetup::keep_series asks for every value. Offline code: it allocates.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "ilcan/drivers/bus_load.hpp"
#include "ilcan/drivers/candump_log.hpp"
#include "ilcan/drivers/error_frame.hpp"
#include "ilcan/drivers/frame_directory.hpp"

namespace ilcan::drivers {

//! One bus of the report.
struct TraceReportBus {
  std::string name;       //!< the configuration's name ("can0")
  std::string interface;  //!< the trace's interface name of this bus
  BusTiming timing;       //!< bit rates (exact wire time of each frame, for the load)
};

//! One device of the report.
struct TraceReportDevice {
  std::string name;     //!< "j1", "imu"
  std::size_t bus = 0;  //!< index into TraceReportSetup::buses
  std::uint8_t node = 0;
};

//! What the report is given besides the trace.
struct TraceReportSetup {
  std::vector<TraceReportBus> buses;
  //! Drive j is the FrameDirectory's device j.
  std::vector<TraceReportDevice> drives;
  //! The FrameDirectory's kImuDevice, if any.
  std::optional<TraceReportDevice> imu;
  std::uint8_t master_node = 0;           //!< the master's node id (its heartbeat)
  std::uint32_t master_heartbeat_ms = 0;  //!< the master's configured heartbeat period [ms]
  std::uint32_t sync_period_us = 0;       //!< the configured SYNC (control) period T [us], > 0
  //! Keep every value of every series in order (TraceSeries::values: the SYNC intervals and
  //! TPDO1 latencies for --out's CSV files; heartbeat gaps).
  bool keep_series = false;
};

//! A timed text event.
struct TraceEvent {
  std::int64_t t_ns = 0;  //!< frame time [ns since the epoch]
  std::string text;
  bool operator==(const TraceEvent&) const = default;
};

//! The distribution of an integer series [ns]. Percentiles are elements of the sorted values,
//! the element at round(p (count - 1)); all 0 when count is 0.
struct TraceSeries {
  std::uint64_t count = 0;
  std::int64_t min = 0;
  std::int64_t p50 = 0;
  std::int64_t p99 = 0;
  std::int64_t max = 0;
  std::vector<std::int64_t> values;  //!< every value in order (TraceReportSetup::keep_series)
  bool operator==(const TraceSeries&) const = default;
};

//! SYNC of one bus.
struct SyncReport {
  static constexpr std::size_t kBins = 22;        //!< histogram bins
  static constexpr std::int64_t kBinNs = 10'000;  //!< histogram bin width [ns]
  std::uint64_t frames = 0;                       //!< SYNC frames
  TraceSeries intervals;  //!< dt between consecutive SYNCs [ns] (p50: the period median)
  //! |dt - T| [ns], saturated for intervals near INT64_MIN (a step back from a stamp past 2262).
  std::int64_t jitter_p50 = 0;
  std::int64_t jitter_p99 = 0;
  std::int64_t jitter_max = 0;
  //! Intervals by dt - T in 10 us bins: bin i covers [(i - 11) 10 us, (i - 10) 10 us); bin 0
  //! holds everything below -100 us, bin 21 everything from +100 us. Sums to intervals.count.
  std::array<std::uint64_t, kBins> histogram{};
  std::uint64_t fast = 0;  //!< intervals shorter than T/2
  //! More than a tenth of the intervals are fast: two SYNC producers.
  bool second_producer = false;
  bool operator==(const SyncReport&) const = default;
};

//! Bus load per window of one bus (LoadWindows).
struct LoadReport {
  static constexpr std::int64_t kWindowNs = 100'000'000;  //!< window [ns]
  static constexpr std::int64_t kMinLastNs = 10'000'000;  //!< a shorter last window: dropped
  std::vector<double> windows;  //!< busy time / window, window i from start_ns + i kWindowNs
  std::int64_t start_ns = -1;   //!< the bus's first frame [ns]; -1: none
  double mean = 0;              //!< over windows; 0 when none
  double max = 0;               //!< the largest window load (0 when none)
  std::size_t max_window = 0;   //!< its index (the first such)
  std::uint64_t outside = 0;    //!< frames in no window (LoadWindows::outside)
  std::uint64_t before = 0;     //!< of which before the bus's first frame
  bool operator==(const LoadReport&) const = default;
};

//! The master's heartbeat on one bus.
struct MasterReport {
  std::uint64_t beats = 0;
  TraceSeries gaps;  //!< between consecutive beats [ns]
  //! The median gap is under half the configured period: two producers with its node id.
  bool too_fast = false;
  bool operator==(const MasterReport&) const = default;
};

//! Frames per FrameRole (indexed by the enum's value).
inline constexpr std::size_t kFrameRoles = static_cast<std::size_t>(FrameRole::kForeignNode) + 1;

//! One bus.
struct BusReport {
  std::string name;          //!< TraceReportBus::name
  std::string interface;     //!< TraceReportBus::interface
  std::uint64_t frames = 0;  //!< every frame on this bus: error_frames + sum of roles
  std::array<std::uint64_t, kFrameRoles> roles{};  //!< data/remote frames per FrameRole
  SyncReport sync;
  LoadReport load;
  std::uint64_t rpdo_cycles = 0;   //!< SYNC windows that closed with at least one setpoint
  std::uint64_t split_cycles = 0;  //!< of which split: a setpoint missing, or one twice
  std::vector<TraceEvent> splits;  //!< one per split cycle, at the SYNC that closed it
  std::uint64_t error_frames = 0;
  BusCondition worst = BusCondition::kUnknown;  //!< the worst condition the error frames name
  std::vector<TraceEvent> errors;               //!< one per error frame
  MasterReport master;
  bool operator==(const BusReport&) const = default;
};

//! One device.
struct NodeReport {
  std::string name;
  std::size_t bus = 0;
  std::uint8_t node = 0;
  bool drive = true;              //!< false: the IMU
  std::uint64_t statuswords = 0;  //!< statuswords seen (TPDO1, SDO upload of 0x6041)
  //! CiA 402 state changes: "<state> (statusword 0xHHHH, TPDO1|SDO)".
  std::vector<TraceEvent> states;
  std::vector<TraceEvent> emcy;  //!< describe_emcy's text
  //! SYNC -> TPDO1 [ns], in [0, T): of each TPDO1 from the later of its bus's last two SYNCs
  //! stamped at or before it, when less than T after it.
  TraceSeries latency;
  std::uint64_t beats = 0;
  TraceSeries beat_gaps;  //!< between consecutive heartbeats [ns]
  //! What a gap is judged against [ms]: 0x1017 as the master wrote it by SDO, else the median
  //! gap; late_beats: gaps longer than 1.5 times it.
  double expected_beat_ms = 0;
  bool expected_from_sdo = false;
  std::uint64_t late_beats = 0;
  std::vector<TraceEvent> nmt_states;  //!< heartbeat state changes ("operational", ...)
  bool operator==(const NodeReport&) const = default;
};

//! Heartbeats of a node id on a bus that is neither a device there nor the master.
struct ForeignHeartbeat {
  std::size_t bus = 0;
  std::uint8_t node = 0;
  std::uint64_t count = 0;
  bool operator==(const ForeignHeartbeat&) const = default;
};

//! Everything the report says. Frame counts add up: every frame entry of the trace is in
//! unknown_interface_frames or in exactly one BusReport::frames, and there either an error
//! frame or in exactly one role.
struct TraceReport {
  std::uint64_t entries = 0;                   //!< every entry (frames and DROPCOUNT lines)
  std::uint64_t frames = 0;                    //!< frame entries
  std::int64_t t0_ns = 0;                      //!< the first frame's time (0 when none)
  std::int64_t t_last_ns = 0;                  //!< the latest frame time (0 when none)
  std::uint64_t unknown_interface_frames = 0;  //!< on interfaces no bus has
  //! Frames of a configured role that do not decode (wrong length), or of no device.
  std::uint64_t unmapped = 0;
  std::vector<BusReport> buses;   //!< in setup order
  std::vector<NodeReport> nodes;  //!< the drives in order, then the IMU
  std::vector<TraceEvent> nmt;    //!< NMT commands, "<command> to node N on <bus>"
  std::vector<ForeignHeartbeat> foreign_heartbeats;  //!< ascending by (bus, node)
  //! Any sign of a second master: a SYNC second producer is not one of them (reported per
  //! bus), a master heartbeat too_fast or a foreign heartbeat is.
  bool second_master = false;
  bool operator==(const TraceReport&) const = default;
};

class TraceReportBuilder {
 public:
  //! directory: the frame vocabulary of the setup's devices (drive j its device j, the IMU
  //! kImuDevice) on setup.buses.size() buses.
  //! @throws std::invalid_argument for a sync_period_us of 0, a device on no bus, or a
  //! directory of another bus count.
  TraceReportBuilder(TraceReportSetup setup, FrameDirectory directory);
  ~TraceReportBuilder();
  TraceReportBuilder(TraceReportBuilder&&) noexcept;
  TraceReportBuilder& operator=(TraceReportBuilder&&) noexcept;

  //! One batch: log.entries the batch, log.interfaces every name so far.
  void add(const CandumpLog& log);
  //! The report of everything added; the builder starts over.
  [[nodiscard]] TraceReport finish();

 private:
  struct State;
  TraceReportSetup setup_;
  FrameDirectory directory_;
  std::unique_ptr<State> s_;
};

}  // namespace ilcan::drivers
