// CiA 402 master state machine for one drive: statusword in, controlword out, once per cycle.
//
//   switch-on disabled ─shutdown 0x06─► ready to switch on ─switch on 0x07─► switched on
//        ─enable operation 0x0F─► operation enabled        (CiA 402 transitions 2, 3, 4)
//
// step(statusword) decodes the drive state and returns the controlword that moves it one
// transition towards the requested target (or holds it there). Going down is one command:
// disable voltage 0x00 (→ switch-on disabled, transitions 7/9/10/12), shutdown 0x06
// (→ ready to switch on, 6/8), switch on 0x07 (operation enabled → switched on, 5), quick stop
// 0x02 (operation enabled → quick stop active, 11; ready/switched on → switch-on disabled, 7/10).
// From quick stop active any target other than quick stop goes through switch-on disabled (12).
//
// Faults are never reset behind the caller's back. In fault (or fault reaction active) the
// master sends 0x00; fault_reset() makes a rising edge of bit 7: one cycle with bit 7 low, then
// 0x80 until the drive leaves the fault state.
// Safety latch: after request(), a fault, or the drive leaving a reached target by itself (a
// drive-side quick stop, STO, a drop from operation enabled), stops the climb — the master sends
// disable voltage 0x00 and reports kFault or kDropped until the caller request()s again, or a
// fault_reset() clears the fault (the reset is the caller's acknowledgement: the master then
// resumes towards the target; request(kSwitchOnDisabled) first to reset without re-enabling).
//
// Real-time: every member is noexcept and allocation-free, no locks.
#pragma once

#include <cstdint>
#include <string_view>

#include "ilcan/drivers/canopen.hpp"

namespace ilcan::drivers::canopen {

//! Where the caller wants the drive.
enum class DriveTarget : std::uint8_t {
  kSwitchOnDisabled,  //!< power stage off, "disable voltage"
  kReadyToSwitchOn,   //!< "shutdown"
  kSwitchedOn,        //!< "switch on" (power stage on, no torque)
  kOperationEnabled,  //!< "enable operation" (torque follows the target)
  kQuickStop,         //!< "quick stop" (0x605A decides the reaction; ends in quick stop active
                      //!< or switch-on disabled)
};
[[nodiscard]] std::string_view to_string(DriveTarget t) noexcept;

//! What the master is doing.
enum class Cia402Status : std::uint8_t {
  kTransition,  //!< on the way to the target
  kReached,     //!< the drive is in the target state
  kFault,       //!< the drive is in fault / fault reaction; no reset requested
  kFaultReset,  //!< making the fault-reset edge, waiting for the drive to leave fault
  kDropped,     //!< the drive left the reached target by itself; holding 0x00 until request()
};
[[nodiscard]] std::string_view to_string(Cia402Status s) noexcept;

class Cia402Master {
 public:
  constexpr Cia402Master() noexcept = default;

  //! New target; clears the fault / dropped latch.
  void request(DriveTarget target) noexcept {
    target_ = target;
    latched_ = false;
    reached_once_ = false;
  }
  void enable() noexcept { request(DriveTarget::kOperationEnabled); }
  void quick_stop() noexcept { request(DriveTarget::kQuickStop); }
  void disable_voltage() noexcept { request(DriveTarget::kSwitchOnDisabled); }
  void shutdown() noexcept { request(DriveTarget::kReadyToSwitchOn); }
  //! One fault-reset edge (bit 7 low for a cycle, then high until the drive leaves fault);
  //! waits through fault reaction active. Ignored when the drive is not in fault at the next
  //! step. When the drive leaves fault, the latch is cleared and the target pursued again.
  void fault_reset() noexcept { reset_ = ResetPhase::kLow; }

  //! One cycle: the statusword just received → the controlword to send.
  [[nodiscard]] std::uint16_t step(std::uint16_t statusword) noexcept;

  //! The state decoded from the last statusword.
  [[nodiscard]] DriveState state() const noexcept { return state_; }
  [[nodiscard]] DriveTarget target() const noexcept { return target_; }
  [[nodiscard]] Cia402Status status() const noexcept { return status_; }
  //! True when the last statusword showed the target state.
  [[nodiscard]] bool target_reached() const noexcept { return status_ == Cia402Status::kReached; }
  [[nodiscard]] std::uint16_t statusword() const noexcept { return statusword_; }
  [[nodiscard]] std::uint16_t controlword() const noexcept { return controlword_; }
  //! Fault resets completed (the drive left fault after our edge).
  [[nodiscard]] std::uint32_t fault_resets() const noexcept { return fault_resets_; }
  //! Cycles stepped since the last request() [cycles].
  [[nodiscard]] std::uint32_t cycles_since_request() const noexcept { return cycles_; }

  //! True when state s counts as target t reached.
  [[nodiscard]] static constexpr bool reached(DriveState s, DriveTarget t) noexcept {
    switch (t) {
      case DriveTarget::kSwitchOnDisabled:
        return s == DriveState::kSwitchOnDisabled;
      case DriveTarget::kReadyToSwitchOn:
        return s == DriveState::kReadyToSwitchOn;
      case DriveTarget::kSwitchedOn:
        return s == DriveState::kSwitchedOn;
      case DriveTarget::kOperationEnabled:
        return s == DriveState::kOperationEnabled;
      case DriveTarget::kQuickStop:
        return s == DriveState::kQuickStopActive || s == DriveState::kSwitchOnDisabled;
    }
    return false;
  }

 private:
  enum class ResetPhase : std::uint8_t { kNone, kLow, kHigh };

  DriveTarget target_ = DriveTarget::kSwitchOnDisabled;
  DriveState state_ = DriveState::kNotReadyToSwitchOn;
  Cia402Status status_ = Cia402Status::kTransition;
  ResetPhase reset_ = ResetPhase::kNone;
  bool latched_ = false;       //!< fault or drop seen since request(): no climbing
  bool reached_once_ = false;  //!< the target was reached since request()
  std::uint16_t statusword_ = 0;
  std::uint16_t controlword_ = kCwDisableVoltage;
  std::uint32_t fault_resets_ = 0;
  std::uint32_t cycles_ = 0;
};

//! The controlword that moves a drive in state s one transition towards target t (no faults,
//! no latch): the table the master applies.
[[nodiscard]] std::uint16_t cia402_next_controlword(DriveState s, DriveTarget t) noexcept;

}  // namespace ilcan::drivers::canopen
