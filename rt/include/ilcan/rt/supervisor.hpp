// The safety supervisor of the real-time loop: every cycle it checks what came from the bus and
// what the control law computed, and names the first reason to stop — joint, value, limit and
// cycle — with the kind of stop it calls for.
//
// Stop categories, in the spirit of IEC 60204-1 §9.2.2 (the drive's STO and brake are outside
// this software; ilcan decides only how it takes the robot down):
//   kImmediate  (control is lost: category 0/1 as the drive executes it) — zero torque and quick
//               stop at once on every drive, so the drive's own quick-stop ramp and brake logic
//               take over, then disable voltage. Causes: feedback missing from a drive for more
//               than `feedback_timeout_cycles`, heartbeat lost, EMCY, a drive leaving operation
//               enabled (fault, quick stop, disabled) by itself, bus-off, a bus that refuses
//               frames (down), a non-finite value in the control law, a drive that does not
//               reach operation enabled within `enable_timeout_cycles`.
//   kControlled (control still works: category 1) — a controlled halt: every joint holds the
//               motor position it had when the stop began (PID + that sample's feedforward) for
//               `halt_cycles`, then quick stop and disable voltage. Causes: following error,
//               velocity beyond the joint's limit, torque actual beyond the joint's limit,
//               error-passive, `max_consecutive_overruns` overruns in a row, an operator stop
//               (SIGINT/SIGTERM).
// Overruns below the limit are counted (telemetry) and survived. A stop is latched: the first
// cause wins and stays; later causes only count — except that the first immediate cause found
// after a controlled one is kept as escalation(): control was lost during the halt, so the
// controller cuts the halt short with an immediate stop.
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
  // control works → kControlled
  kFollowingError,    //!< value, limit: |q̄_md − q_m| [rad] (motor side)
  kVelocityLimit,     //!< value, limit: |q̇_m / N| [rad/s] (load side)
  kTorqueLimit,       //!< value, limit: |torque actual| [Nm] (motor side)
  kErrorPassive,      //!< value: error classes, limit: tx/rx counters
  kOverruns,          //!< value: consecutive overruns, limit: allowed [cycles]
  kOperator,          //!< SIGINT/SIGTERM or an explicit request (value: signal number)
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
  std::uint32_t max_consecutive_overruns = 10; //!< overruns in a row before stopping
  double torque_margin = 1.02;                 //!< torque actual may exceed its limit by this
};

//! What the control law produced this cycle for one joint (the supervisor's view).
struct JointCheck {
  double reference_rad = 0;  //!< q̄_md played [rad] (motor side)
  double position_rad = 0;   //!< q_m measured [rad] (motor side)
  double velocity_rad_s = 0; //!< q̇_m estimated [rad/s] (motor side)
  double torque_actual_Nm = 0;  //!< drive's torque actual [Nm] (motor side)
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
  };
  SupervisorOptions options_;
  std::size_t n_ = 0;
  std::array<Limits, kMaxJoints> limits_{};
  StopReason reason_{};
  StopReason escalation_{};
  std::uint64_t later_ = 0;
};

}  // namespace ilcan::rt
