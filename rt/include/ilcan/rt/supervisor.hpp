// The safety supervisor of the real-time loop: every cycle it checks what came from the bus and
// what the control law computed, and names the first reason to stop — joint, value, limit and
// cycle — with the kind of stop it calls for.
//
// Stop categories, in the spirit of IEC 60204-1 §9.2.2 (the drive's STO and brake are outside
// this software; ilcan decides only how it takes the robot down; docs/deployment.md is the
// contract, fault by fault):
//   kImmediate  (control is lost: category 0/1 as the drive executes it) — zero torque and quick
//               stop at once on every drive, so the drive's own quick-stop ramp and brake logic
//               take over, then disable voltage. Causes: feedback missing from a drive for more
//               than `feedback_timeout_cycles`, a drive's heartbeat lost, a drive or the IMU
//               that reset (boot-up message) or reports an NMT state other than operational, an
//               EMCY of a drive that is no longer enabled, a drive leaving operation enabled by
//               itself, a drive that lost the remote bit or (CST) bit 12 "follows the command",
//               bus-off, a bus that refuses frames (down at once; ENOBUFS/EAGAIN for
//               `max_refused_cycles` cycles in a row), a frame only a master sends that is not
//               ours (a second master), more events in a cycle than the list holds, a
//               non-finite value in the control law, a drive that does not reach operation
//               enabled within `enable_timeout_cycles`, a joint too far from the table's first
//               reference to enable, a failing clock, one cycle later than `max_late_periods`,
//               an operator's second stop signal.
//   kControlled (control still works: category 1) — a controlled halt: every joint holds the
//               motor position it had when the stop began (PID + that sample's feedforward) for
//               `halt_cycles`, then operation is disabled. Causes: following error, velocity
//               beyond the joint's limit, torque actual beyond the joint's limit, a measured
//               position outside the joint's range, the torque command (or the drive's internal
//               limit) saturated for `max_saturated_cycles` in a row, error-passive, an EMCY of
//               a drive still enabled (a warning), the IMU lost (heartbeat, EMCY or no sample
//               for `feedback_timeout_cycles`), `max_consecutive_overruns` overruns in a row or
//               more than `max_overrun_permille` of the last `overrun_window` cycles, an operator
//               stop (SIGINT, SIGTERM, SIGHUP, SIGQUIT).
// Overruns below the limits are counted (telemetry) and survived. A stop is latched: the first
// cause wins and stays; later causes only count — except escalation(): the first immediate
// cause after a controlled one, or any other cause while the halt runs (set_halting(true)):
// the halt could not hold the robot, so the controller cuts it short with an immediate stop.
// The latched cause found again where it stays true by its nature through a halt (the IMU
// still silent, the overrun window still above its rate, the held position still beyond its
// limit) is the same finding, not a new one: it neither escalates nor counts as a later cause.
// A following error, velocity, torque or saturation found again still escalates.
//
// Cyclic calls are noexcept, allocation-free and lock-free.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <string_view>

#include "ilcan/config/robot_config.hpp"
#include "ilcan/rt/bus_exchange.hpp"

namespace ilcan::rt {

//! Why the robot is stopped.
enum class StopCause : std::uint8_t {
  kNone = 0,
  // control lost → kImmediate
  kFeedbackMissing,   //!< value: cycles without a TPDO, limit: the timeout [cycles]
  kHeartbeatLost,     //!< value: silent for [ms]
  kEmcy,              //!< value: EMCY error code, limit: error register
  kDriveLeftOperation,//!< value: statusword
  kBusOff,            //!< value: error classes
  kBusDown,           //!< value: BusStatus of the refusal
  kNonFinite,         //!< a NaN/Inf in the control law (value: 0)
  kEnableTimeout,     //!< value: statusword of the first drive not enabled, limit: [cycles]
  kDeviceReset,       //!< a device sent its boot-up message (it reset)
  kNmtStateLost,      //!< value: the NMT state a device reports (not operational)
  kForeignFrame,      //!< value: CAN id of a master's frame that is not ours
  kEventOverflow,     //!< value: events dropped in the cycle, limit: the list's size
  kTxRefused,         //!< value: consecutive cycles with refused frames, limit: allowed
  kStatusBits,        //!< value: statusword, limit: the bit mask it lost
  kStartPosition,     //!< value: |q_m − q̄_md(0)| [rad], limit: the start tolerance [rad]
  kClockError,        //!< the cyclic sleep failed (value: 0)
  kLateCycle,         //!< value: lateness [periods], limit: allowed [periods]
  kOperatorImmediate, //!< a second stop signal (value: signal number)
  kDisableTimeout,    //!< value: statusword of the first drive not disabled, limit: [cycles]
  kEndState,          //!< a drive not in switch on disabled when the stop phases ended
                      //!< (value: its statusword; fault, or it ignored the commands)
  // control works → kControlled
  kFollowingError,    //!< value, limit: |q̄_md − q_m| [rad] (motor side)
  kVelocityLimit,     //!< value, limit: |q̇_m / N| [rad/s] (load side)
  kTorqueLimit,       //!< value, limit: |torque actual| [Nm] (motor side)
  kErrorPassive,      //!< value: error classes, limit: tx/rx counters
  kOverruns,          //!< value: consecutive overruns, limit: allowed [cycles]
  kOverrunRate,       //!< value: overruns in the window [‰], limit: allowed [‰]
  kPositionLimit,     //!< value: q_m / N [rad] (load side), limit: the bound it passed
  kSaturation,        //!< value: cycles saturated in a row, limit: allowed [cycles]
  kEmcyWarning,       //!< value: EMCY error code, limit: error register (drive still enabled)
  kImuLost,           //!< value: cycles without a sample (or EMCY code), limit: allowed
  kOperator,          //!< SIGINT/SIGTERM/SIGHUP/SIGQUIT or a request (value: signal number)
};

//! How to stop (see the file comment).
enum class StopCategory : std::uint8_t { kNone = 0, kImmediate, kControlled };

[[nodiscard]] StopCategory category_of(StopCause c) noexcept;
[[nodiscard]] std::string_view to_string(StopCause c) noexcept;
[[nodiscard]] std::string_view to_string(StopCategory c) noexcept;

//! Joint index of a stop that concerns no particular joint.
inline constexpr std::uint8_t kNoJoint = 0xFF;

//! The latched stop.
struct StopReason {
  StopCause cause = StopCause::kNone;  //!< first cause
  std::uint8_t joint = kNoJoint;       //!< joint index (0-based), or kNoJoint
  std::uint8_t bus = 0;                //!< bus index, for bus causes
  double value = 0;                    //!< found (unit per cause)
  double limit = 0;                    //!< allowed (unit per cause)
  std::uint64_t cycle = 0;             //!< cycle it was found in
  [[nodiscard]] bool stopped() const noexcept { return cause != StopCause::kNone; }
  [[nodiscard]] StopCategory category() const noexcept { return category_of(cause); }
};

//! "cycle 812: following error on joint 3 (node 3): 0.0712 rad > 0.05 rad — controlled halt".
[[nodiscard]] std::string describe(const StopReason& r, const config::RobotConfig& cfg);

//! Thresholds (the joints' limits come from the configuration).
struct SupervisorOptions {
  std::uint32_t feedback_timeout_cycles = 3;   //!< cycles without a TPDO before stopping
  //! A device's first TPDO may take this long after activation [cycles] (the controller's
  //! cycle 0 NMT-starts the nodes; a drive may need a few ms from pre-operational to
  //! operational). Once heard from, feedback_timeout_cycles applies. Never below it.
  std::uint32_t first_feedback_cycles = 100;
  std::uint32_t max_consecutive_overruns = 10; //!< overruns in a row before stopping (0: off)
  std::uint32_t overrun_window = 1000;         //!< cycles the overrun rate is taken over
  std::uint32_t max_overrun_permille = 50;     //!< overruns allowed in the window [‰] (0: off)
  std::uint32_t max_late_periods = 10;         //!< one cycle may be this late [periods] (0: off)
  std::uint32_t max_refused_cycles = 3;        //!< cycles in a row with refused frames
  std::uint32_t max_saturated_cycles = 200;    //!< cycles in a row at the torque clamp
  double torque_margin = 1.02;                 //!< torque actual may exceed its limit by this
};

//! What the control law produced this cycle for one joint (the supervisor's view).
struct JointCheck {
  double reference_rad = 0;  //!< q̄_md played [rad] (motor side)
  double position_rad = 0;   //!< q_m measured [rad] (motor side)
  double velocity_rad_s = 0; //!< q̇_m estimated [rad/s] (motor side)
  double torque_actual_Nm = 0;  //!< drive's torque actual [Nm] (motor side)
  bool saturated = false;    //!< the command is at its clamp, or the drive limits it (bit 11)
};

class Supervisor {
 public:
  //! @throws std::invalid_argument for more than kMaxJoints joints.
  Supervisor(const config::RobotConfig& cfg, const SupervisorOptions& options = {});

  //! Bus-side checks of a cycle: events and per-drive feedback. enabled[j]: joint j's drive has
  //! reached operation enabled and must stay there. Returns the latched reason.
  const StopReason& check_bus(std::uint64_t cycle, std::span<const BusEvent> events,
                              const BusExchange& ex, std::span<const bool> enabled) noexcept;
  //! Control-side checks of a cycle (only while the table is held or played).
  const StopReason& check_control(std::uint64_t cycle,
                                  std::span<const JointCheck> joints) noexcept;
  //! Overrun bookkeeping: consecutive overruns now.
  const StopReason& check_overruns(std::uint64_t cycle, std::uint64_t consecutive) noexcept;
  //! Timing of one cycle from the loop: overrun (late), how late [periods], the clock failed.
  //! Keeps the overrun window and checks every timing rule (including check_overruns).
  const StopReason& check_timing(std::uint64_t cycle, bool overrun, std::uint64_t consecutive,
                                 double late_periods, bool clock_error) noexcept;
  //! What transmit() could not send this cycle (refused frames, first refusal, its bus).
  const StopReason& check_transmit(std::uint64_t cycle, std::size_t refused,
                                   drivers::BusStatus status, std::size_t bus) noexcept;
  //! Events the exchange could not keep this cycle.
  const StopReason& check_events_dropped(std::uint64_t cycle, std::uint64_t dropped) noexcept;
  //! While true, any later cause escalates (the controlled halt could not hold the robot).
  void set_halting(bool on) noexcept { halting_ = on; }
  //! Latches a cause from outside (operator stop, a non-finite value). First cause wins.
  void trip(const StopReason& r) noexcept;

  [[nodiscard]] const StopReason& reason() const noexcept { return reason_; }
  [[nodiscard]] bool stopped() const noexcept { return reason_.stopped(); }
  //! Causes found after the first one (not latched), ever.
  [[nodiscard]] std::uint64_t later_causes() const noexcept { return later_; }
  //! The first kImmediate cause found after a kControlled first cause (cause kNone if none).
  [[nodiscard]] const StopReason& escalation() const noexcept { return escalation_; }
  [[nodiscard]] const SupervisorOptions& options() const noexcept { return options_; }

 private:
  struct Limits {
    double following_rad = 0;   //!< motor side
    double velocity_rad_s = 0;  //!< load side
    double torque_Nm = 0;       //!< motor side
    double gear = 1;
    double position_min_rad = 0;  //!< load side
    double position_max_rad = 0;  //!< load side (min == max: not checked)
  };
  SupervisorOptions options_;
  std::size_t n_ = 0;
  std::array<Limits, kMaxJoints> limits_{};
  std::array<std::uint32_t, kMaxJoints> saturated_{};  //!< cycles in a row at the clamp
  std::array<bool, kMaxJoints> heard_{};  //!< joint j's drive has sent a TPDO1 since activation
  bool imu_heard_ = false;                //!< the IMU has sent a sample since activation
  std::uint32_t refused_cycles_ = 0;                    //!< cycles in a row with refusals
  //! Overrun window: one bit per cycle in a ring of 64-bit words (window ≤ 4096 cycles).
  std::array<std::uint64_t, 64> window_{};
  std::uint32_t window_pos_ = 0;
  std::uint32_t window_count_ = 0;  //!< overruns in the window
  std::uint64_t window_filled_ = 0; //!< cycles seen (up to the window)
  bool halting_ = false;
  bool has_imu_ = false;
  StopReason reason_{};
  StopReason escalation_{};
  std::uint64_t later_ = 0;
};

}  // namespace ilcan::rt
