// CiA 402 master state machine (cia402.hpp).
#include "ilcan/drivers/cia402.hpp"

namespace ilcan::drivers::canopen {
namespace {

//! Position on the ladder switch-on disabled (0) .. operation enabled (3); -1 off the ladder.
constexpr int rank(DriveState s) noexcept {
  switch (s) {
    case DriveState::kSwitchOnDisabled:
      return 0;
    case DriveState::kReadyToSwitchOn:
      return 1;
    case DriveState::kSwitchedOn:
      return 2;
    case DriveState::kOperationEnabled:
      return 3;
    default:
      return -1;
  }
}

constexpr int rank(DriveTarget t) noexcept {
  switch (t) {
    case DriveTarget::kSwitchOnDisabled:
      return 0;
    case DriveTarget::kReadyToSwitchOn:
      return 1;
    case DriveTarget::kSwitchedOn:
      return 2;
    case DriveTarget::kOperationEnabled:
      return 3;
    case DriveTarget::kQuickStop:
      return -1;
  }
  return -1;
}

//! The command that holds rung r (and reaches it from above in one transition).
constexpr std::uint16_t hold(int r) noexcept {
  switch (r) {
    case 1:
      return kCwShutdown;
    case 2:
      return kCwSwitchOn;
    case 3:
      return kCwEnableOperation;
    default:
      return kCwDisableVoltage;
  }
}

}  // namespace

std::string_view to_string(DriveTarget t) noexcept {
  switch (t) {
    case DriveTarget::kSwitchOnDisabled:
      return "switch on disabled";
    case DriveTarget::kReadyToSwitchOn:
      return "ready to switch on";
    case DriveTarget::kSwitchedOn:
      return "switched on";
    case DriveTarget::kOperationEnabled:
      return "operation enabled";
    case DriveTarget::kQuickStop:
      return "quick stop";
  }
  return "invalid";
}

std::string_view to_string(Cia402Status s) noexcept {
  switch (s) {
    case Cia402Status::kTransition:
      return "in transition";
    case Cia402Status::kReached:
      return "target reached";
    case Cia402Status::kFault:
      return "fault";
    case Cia402Status::kFaultReset:
      return "fault reset";
    case Cia402Status::kDropped:
      return "dropped out of the target state";
  }
  return "invalid";
}

std::uint16_t cia402_next_controlword(DriveState s, DriveTarget t) noexcept {
  switch (s) {
    case DriveState::kNotReadyToSwitchOn:
    case DriveState::kFault:
    case DriveState::kFaultReactionActive:
      return kCwDisableVoltage;  // wait for the drive (or for a fault reset)
    case DriveState::kQuickStopActive:
      // Stay for a quick stop; anything else leaves through switch-on disabled (transition 12).
      return t == DriveTarget::kQuickStop ? std::uint16_t{kCwQuickStop}
                                          : std::uint16_t{kCwDisableVoltage};
    default:
      break;
  }
  if (t == DriveTarget::kQuickStop) return kCwQuickStop;
  const int rs = rank(s);
  const int rt = rank(t);
  if (rs < rt) return hold(rs + 1);  // one rung up: 2, 3, 4
  return hold(rt);                   // hold, or straight down: 5, 6, 7, 8, 9, 10
}

std::uint16_t Cia402Master::step(std::uint16_t statusword) noexcept {
  statusword_ = statusword;
  state_ = decode_statusword(statusword);
  if (cycles_ != UINT32_MAX) ++cycles_;

  if (state_ == DriveState::kFault || state_ == DriveState::kFaultReactionActive) {
    latched_ = true;
    if (state_ == DriveState::kFault && reset_ == ResetPhase::kLow) {
      controlword_ = kCwDisableVoltage;  // bit 7 low for one cycle ...
      reset_ = ResetPhase::kHigh;
    } else if (state_ == DriveState::kFault && reset_ == ResetPhase::kHigh) {
      controlword_ = kCwFaultReset;  // ... then high: the rising edge
    } else {
      controlword_ = kCwDisableVoltage;  // fault reaction running: the reset waits
    }
    status_ = reset_ == ResetPhase::kNone ? Cia402Status::kFault : Cia402Status::kFaultReset;
    return controlword_;
  }
  if (reset_ == ResetPhase::kHigh) {
    // The drive left fault after our edge: the caller's reset acknowledges the fault, so the
    // climb towards the target resumes.
    ++fault_resets_;
    latched_ = false;
    reached_once_ = false;
  }
  reset_ = ResetPhase::kNone;

  if (reached(state_, target_)) {
    reached_once_ = true;
    status_ = Cia402Status::kReached;
    controlword_ = cia402_next_controlword(state_, target_);
    return controlword_;
  }
  if (reached_once_) latched_ = true;  // left the target by itself
  if (latched_) {
    status_ = Cia402Status::kDropped;
    controlword_ = kCwDisableVoltage;
    return controlword_;
  }
  status_ = Cia402Status::kTransition;
  controlword_ = cia402_next_controlword(state_, target_);
  return controlword_;
}

}  // namespace ilcan::drivers::canopen
