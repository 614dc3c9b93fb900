// The controller of `ilcan-rt`: the cyclic part of the lifecycle (ARCHITECTURE.md) after the
// drives were booted over SDO (device_boot.hpp). Every cycle:
//   receive TPDOs/IMU (BusExchange) → supervise → compute → RPDOs + SYNC.
// Control law per joint j (decentralized, motor side):
//   u_j = clamp(PID(q̄_md,j − q_m,j) + τ_ff,j, ±torque limit),
// with q̄_md and τ_ff the table's sample (control/tables.hpp), sent as target torque in 0.1 %
// of the rated torque.
//
// Phases (the graph is next_phase(), a pure function; cycle() gathers its inputs):
//   kEnabling   every drive's first TPDO is awaited; then each joint's motor position is checked
//               against the table's first reference (start_tolerance_rad: farther → immediate
//               stop kStartPosition, nothing is enabled); then the CiA 402 masters walk every
//               drive to operation enabled. Each joint holds sample 0 (its PID, clean, on the
//               first reference, plus the first feedforward) from the cycle its drive is seen
//               in operation enabled — its brake is released then — and gets 0 Nm before; the
//               supervisor's checks run from the enable request on (a joint not yet enabled
//               has no following error). Timeout → immediate stop.
//   kSettling   hold sample 0 (reference and feedforward) for settle_cycles.
//   kPlaying    one table sample per cycle (a skipped period delays the rest of the table by
//               one period: the table is never played faster than it was written; the
//               velocity and the PID use the real elapsed time).
//   kHolding    after the last sample: hold the final reference for final_hold_cycles and
//               until every watched device (drives, IMU) has sent a heartbeat after that time,
//               then the normal end, kDisableOperation. A heartbeat that stopped less than the
//               consumer time before the end is so found while the drives still hold the arm
//               (heartbeat lost, immediate stop), never after a "completed" run. The wait is
//               at most one producer period normally (the consumer time if a device is silent).
//   kHalting    controlled halt (supervisor.hpp): hold the motor positions the stop began at
//               with that sample's feedforward for halt_cycles (the PIDs rebased: no derivative
//               kick), then kDisableOperation. Any cause found meanwhile escalates to kQuickStop.
//   kDisableOperation  the hold law still on; disable operation 0x07 until every drive is at
//               most switched on (the drive's brake logic takes over), then kDisabling; a drive
//               that does not follow within stop_timeout_cycles → immediate stop.
//   kQuickStop  zero torque + quick stop on every drive until each has finished its own stop:
//               switch on disabled (options 1–4 go there after their ramp), fault, or quick
//               stop active and either at a standstill — statusword bit 10 (target reached:
//               CiA 402 sets it when the quick stop is over, options 5–8; believed only after
//               a TPDO in this quick stop showed it clear) or the motor measured below
//               standstill_rad_s in kStandstillCycles quick-stop TPDOs in a row — or not
//               stopping: faster than 1.5 × its speed at the stop + 10 × standstill_rad_s in
//               kStandstillCycles TPDOs in a row (a link falling through a drive whose stop
//               does not hold it: its brake must take over). A drive whose TPDO is missing
//               (> feedback_timeout_cycles) is not waited for. Disable voltage before that
//               would switch the power stage off mid-ramp. At most quick_stop_timeout_cycles
//               (1000: 1 s at 1 ms; the brake stops what is still moving then), then
//   kDisabling  disable voltage until every drive is switch on disabled (or the timeout), then
//               NMT stop to every node and
//   kDone       nothing more is sent. A stop is never silent: reason() says why.
// Every cycle also sends the master's heartbeat when due (BusExchange), so that every drive
// stops itself (0x1016 consumer, 0x6007 reaction) when this loop stops cycling for any reason.
// The first cycle NMT-starts every configured node before its SYNC (ControllerOptions).
// A bus that goes bus-off (error frame) or down (ENETDOWN/ENODEV on send) is lost: nothing more
// is sent on it (BusExchange::set_bus_lost), its drives stop themselves on the master
// heartbeat, and the stop phases judge only the drives on the other buses.
#pragma once

#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "ilcan/config/robot_config.hpp"
#include "ilcan/control/pid.hpp"
#include "ilcan/control/table_player.hpp"
#include "ilcan/control/tables.hpp"
#include "ilcan/drivers/can_bus.hpp"
#include "ilcan/drivers/cia402.hpp"
#include "ilcan/rt/bus_exchange.hpp"
#include "ilcan/rt/supervisor.hpp"

namespace ilcan::rt {

enum class Phase : std::uint8_t {
  kEnabling,
  kSettling,
  kPlaying,
  kHolding,
  kHalting,
  kDisableOperation,
  kQuickStop,
  kDisabling,
  kDone,
};
[[nodiscard]] std::string_view to_string(Phase p) noexcept;

//! What the phase graph needs to know of one cycle.
struct PhaseInputs {
  StopCategory stop = StopCategory::kNone;  //!< category of the latched stop (kNone: none)
  bool escalated = false;     //!< an escalation was found (supervisor.hpp)
  bool all_enabled = false;   //!< every drive reached operation enabled (kEnabling)
  bool phase_done = false;    //!< the phase's own condition: settle/hold/halt time over, table
                              //!< finished, or every drive in the state the phase waits for
  bool phase_timeout = false; //!< the phase's wait ran out (kQuickStop, kDisabling)
};
//! The controller's phase graph (see the file comment): the phase after p given this cycle's
//! inputs. Pure; one transition per call.
[[nodiscard]] Phase next_phase(Phase p, const PhaseInputs& in) noexcept;

struct ControllerOptions {
  SupervisorOptions supervisor{};            //!< thresholds of the supervisor
  std::uint32_t heartbeat_timeout_ms = 300;  //!< consumer time per device (0: not watched)
  std::uint32_t enable_timeout_cycles = 2000;  //!< kEnabling may last this long [cycles]
  std::uint32_t settle_cycles = 200;         //!< hold sample 0 this long before playing [cycles]
  std::uint32_t final_hold_cycles = 300;     //!< hold the last sample this long [cycles]
  std::uint32_t halt_cycles = 100;           //!< controlled halt lasts this long [cycles]
  std::uint32_t stop_timeout_cycles = 200;   //!< kDisableOperation / kDisabling wait [cycles]
  //! kQuickStop waits at most this long for every drive's own quick-stop ramp [cycles]
  std::uint32_t quick_stop_timeout_cycles = 1000;
  //! A drive in quick stop active whose motor turns slower than this is at a standstill
  //! [rad/s, motor side] (20-bit encoder at 1 kHz: 0.006 rad/s per count)
  double standstill_rad_s = 0.1;
  bool master_heartbeat = true;              //!< send cfg.master's heartbeat from the loop
  //! NMT start each configured node (000#01nn, per node, not a broadcast) in the first cycle,
  //! before its RPDOs and SYNC: right before cyclic operation, after the real-time setup of
  //! the thread that runs the loop (device_boot.hpp leaves every node pre-operational).
  bool start_nodes = true;
};

//! The most cycles a run of a table of `samples` samples can take with these options and
//! control period [µs]: every phase to its timeout, the final hold's heartbeat wait included
//! (the callers' loop bound, e.g. `ilcan-rt`'s).
[[nodiscard]] std::uint64_t max_run_cycles(const ControllerOptions& o, std::uint64_t samples,
                                           std::uint32_t control_period_us) noexcept;

//! Quick stop active with the motor below standstill_rad_s (or speeding up, see kQuickStop)
//! for this many TPDOs in a row ends the wait for that drive's quick stop.
inline constexpr std::uint32_t kStandstillCycles = 3;

//! What one cycle did (for telemetry and the caller's loop).
struct CycleInfo {
  std::uint64_t cycle = 0;        //!< index of this cycle
  Phase phase = Phase::kEnabling; //!< phase after this cycle
  std::size_t sample = 0;         //!< table sample applied (while settling/playing/holding)
  bool playing = false;           //!< the sample came from the running table
};

class Controller {
 public:
  //! Configure: checks the tables against the configuration (check_tables), sizes everything.
  //! bus: the controller's CanBus; bus_iface[i] = interface of configured bus i (identity when
  //! empty). The tables must outlive the controller.
  //! @throws control::TablesError or std::invalid_argument naming what is wrong.
  Controller(const config::RobotConfig& cfg, const control::Tables& tables, drivers::CanBus& bus,
             std::vector<std::size_t> bus_iface = {}, const ControllerOptions& options = {});

  //! Starts watching heartbeats from now_ns (call once, after the boot).
  void activate(std::int64_t now_ns) noexcept;
  //! One control cycle at now_ns [ns] (see the file comment). periods: control periods since
  //! the previous cycle (1 on time; more after the loop skipped grid points).
  CycleInfo cycle(std::int64_t now_ns, std::uint32_t periods = 1) noexcept;
  //! Overrun bookkeeping from the loop: consecutive overruns up to this cycle.
  void note_overruns(std::uint64_t consecutive) noexcept;
  //! Timing of the cycle just run, from the loop (Supervisor::check_timing).
  void note_timing(bool overrun, std::uint64_t consecutive, double late_periods,
                   bool clock_error) noexcept;
  //! Operator stop (SIGINT/SIGTERM/SIGHUP/SIGQUIT): the first a controlled halt, a second one
  //! an immediate stop. Safe from a signal handler (lock-free atomics only).
  void request_stop(int signal_number = 0) noexcept {
    stop_signal_.store(signal_number > 0 ? signal_number : -1, std::memory_order_relaxed);
    stop_requests_.fetch_add(1, std::memory_order_relaxed);
  }
  //! An immediate stop requested from outside (a second signal, a watchdog).
  void request_immediate_stop(int signal_number = 0) noexcept {
    stop_signal_.store(signal_number > 0 ? signal_number : -1, std::memory_order_relaxed);
    stop_requests_.fetch_add(2, std::memory_order_relaxed);
  }

  [[nodiscard]] Phase phase() const noexcept { return phase_; }
  [[nodiscard]] bool done() const noexcept { return phase_ == Phase::kDone; }
  //! The table played to its end and the robot was shut down normally (no stop cause).
  [[nodiscard]] bool completed() const noexcept { return completed_; }
  [[nodiscard]] const StopReason& reason() const noexcept { return supervisor_.reason(); }
  [[nodiscard]] const Supervisor& supervisor() const noexcept { return supervisor_; }
  [[nodiscard]] BusExchange& exchange() noexcept { return exchange_; }
  [[nodiscard]] const BusExchange& exchange() const noexcept { return exchange_; }
  [[nodiscard]] std::uint64_t cycles() const noexcept { return cycle_; }
  //! Cycle the table started playing at (sample 0 played), or -1.
  [[nodiscard]] std::int64_t play_start_cycle() const noexcept { return play_start_; }
  //! Motor position of joint j [rad] as last measured.
  [[nodiscard]] double position_rad(std::size_t j) const noexcept { return q_[j]; }
  //! Torque commanded to joint j in the last cycle [Nm].
  [[nodiscard]] double command_Nm(std::size_t j) const noexcept { return u_[j]; }
  //! Drive j's statusword as last received.
  [[nodiscard]] std::uint16_t statusword(std::size_t j) const noexcept {
    return exchange_.joint(j).statusword;
  }

 private:
  void measure(std::uint32_t periods) noexcept;
  void compute_joint(std::size_t j, double reference, double feedforward,
                     double periods) noexcept;
  void compute(std::span<const double> reference, std::span<const double> feedforward,
               double periods) noexcept;
  void send_nmt_stop() noexcept;
  void note_lost_buses() noexcept;
  void supervise_bus() noexcept;
  void enabling_step() noexcept;
  [[nodiscard]] PhaseInputs inputs() const noexcept;
  void enter(Phase next) noexcept;
  void law(double periods) noexcept;
  [[nodiscard]] bool quick_stops_finished() const noexcept;
  void track_standstill() noexcept;
  [[nodiscard]] bool drives_in(bool (*ok)(drivers::canopen::DriveState)) const noexcept;

  const config::RobotConfig* cfg_;
  ControllerOptions options_;
  drivers::CanBus& bus_;
  std::vector<std::size_t> bus_iface_;
  BusExchange exchange_;
  Supervisor supervisor_;
  control::TablePlayer player_;
  std::size_t n_ = 0;
  double period_s_ = 1e-3;
  std::array<control::Pid, kMaxJoints> pid_{};
  std::array<drivers::canopen::Cia402Master, kMaxJoints> master_{};
  std::array<double, kMaxJoints> rad_per_count_{};
  std::array<double, kMaxJoints> torque_per_unit_{};  //!< [Nm per 0.1 % of rated]
  std::array<double, kMaxJoints> q_{};                //!< q_m [rad]
  std::array<double, kMaxJoints> qd_{};               //!< q̇_m [rad/s], Euler difference
  std::array<std::int32_t, kMaxJoints> last_counts_{};
  std::array<std::int64_t, kMaxJoints> turns_{};      //!< unwrapped I32 overflows
  std::array<bool, kMaxJoints> seen_{};
  std::array<std::uint64_t, kMaxJoints> seen_period_{};  //!< period of the last TPDO1
  std::array<double, kMaxJoints> ref0_{};             //!< the table's first reference [rad]
  std::array<bool, kMaxJoints> enabled_{};
  std::array<std::uint32_t, kMaxJoints> still_{};     //!< QSA TPDOs below standstill in a row
  std::array<std::uint32_t, kMaxJoints> speeding_{};  //!< QSA TPDOs faster than at the stop
  std::array<double, kMaxJoints> stop_speed_{};       //!< |q̇_m| when the quick stop began
  std::array<bool, kMaxJoints> braking_seen_{};       //!< a QSA TPDO with bit 10 clear seen
  std::array<double, kMaxJoints> u_{};                //!< command [Nm]
  std::array<double, kMaxJoints> hold_ref_{};         //!< controlled halt reference [rad]
  std::array<double, kMaxJoints> hold_ff_{};          //!< controlled halt feedforward [Nm]
  std::array<double, kMaxJoints> last_ff_{};          //!< feedforward of the last law [Nm]
  std::array<JointCheck, kMaxJoints> checks_{};
  Phase phase_ = Phase::kEnabling;
  std::uint64_t cycle_ = 0;
  std::uint32_t phase_cycles_ = 0;
  std::int64_t play_start_ = -1;
  std::uint64_t periods_ = 0;     //!< control periods elapsed (cycles + skipped)
  std::size_t sample_ = 0;
  bool table_finished_ = false;   //!< the player passed the last sample
  bool hold_done_ = false;        //!< the final hold ran to its end (normal end)
  std::int64_t hold_over_ns_ = 0;  //!< when the final hold's time was over [ns]
  bool enable_requested_ = false; //!< the start check passed and enable() was requested
  bool completed_ = false;
  bool nonfinite_ = false;
  std::uint32_t stops_handled_ = 0;
  std::atomic<int> stop_signal_{0};
  std::atomic<std::uint32_t> stop_requests_{0};
};

}  // namespace ilcan::rt
