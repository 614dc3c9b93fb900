#include "ilcan/sim/cia402_state_machine.hpp"

namespace ilcan::sim {

using S = DriveState;
using C = Cia402Command;

int Cia402StateMachine::power_on() noexcept {
  last_cw_ = 0;
  return go(S::kNotReadyToSwitchOn, 0);
}

int Cia402StateMachine::self_test_done() noexcept {
  return state_ == S::kNotReadyToSwitchOn ? go(S::kSwitchOnDisabled, 1) : 0;
}

int Cia402StateMachine::on_controlword(std::uint16_t cw, const Conditions& c) noexcept {
  const bool reset_edge = (cw & 0x80U) != 0 && (last_cw_ & 0x80U) == 0;
  last_cw_ = cw;
  if (state_ == S::kFault) {
    return (reset_edge && c.fault_reset_works) ? go(S::kSwitchOnDisabled, 15) : 0;
  }
  const C cmd = decode_controlword(cw);
  switch (state_) {
    case S::kSwitchOnDisabled:
      return cmd == C::kShutdown ? go(S::kReadyToSwitchOn, 2) : 0;
    case S::kReadyToSwitchOn:
      if (cmd == C::kSwitchOn && c.main_voltage) return go(S::kSwitchedOn, 3);
      if (cmd == C::kEnableOperation && c.main_voltage) {
        go(S::kSwitchedOn, 3);  // switch on + enable operation: 3 then 4
        return go(S::kOperationEnabled, 4);
      }
      if (cmd == C::kDisableVoltage || cmd == C::kQuickStop) return go(S::kSwitchOnDisabled, 7);
      return 0;
    case S::kSwitchedOn:
      if (cmd == C::kEnableOperation) return go(S::kOperationEnabled, 4);
      if (cmd == C::kShutdown) return go(S::kReadyToSwitchOn, 6);
      if (cmd == C::kDisableVoltage || cmd == C::kQuickStop) return go(S::kSwitchOnDisabled, 10);
      return 0;
    case S::kOperationEnabled:
      if (cmd == C::kSwitchOn) return go(S::kSwitchedOn, 5);
      if (cmd == C::kShutdown) return go(S::kReadyToSwitchOn, 8);
      if (cmd == C::kDisableVoltage) return go(S::kSwitchOnDisabled, 9);
      if (cmd == C::kQuickStop) return go(S::kQuickStopActive, 11);
      return 0;
    case S::kQuickStopActive:
      if (cmd == C::kDisableVoltage) return go(S::kSwitchOnDisabled, 12);
      if (cmd == C::kEnableOperation && c.quick_stop_holds) return go(S::kOperationEnabled, 16);
      return 0;
    case S::kNotReadyToSwitchOn:
    case S::kFaultReactionActive:
    case S::kFault:
      return 0;
  }
  return 0;
}

int Cia402StateMachine::fault() noexcept {
  if (state_ == S::kFaultReactionActive || state_ == S::kFault) return 0;
  return go(S::kFaultReactionActive, 13);
}

int Cia402StateMachine::fault_reaction_done() noexcept {
  return state_ == S::kFaultReactionActive ? go(S::kFault, 14) : 0;
}

int Cia402StateMachine::quick_stop_done() noexcept {
  return state_ == S::kQuickStopActive ? go(S::kSwitchOnDisabled, 12) : 0;
}

int Cia402StateMachine::disable_voltage() noexcept {
  switch (state_) {
    case S::kReadyToSwitchOn:
      return go(S::kSwitchOnDisabled, 7);
    case S::kOperationEnabled:
      return go(S::kSwitchOnDisabled, 9);
    case S::kSwitchedOn:
      return go(S::kSwitchOnDisabled, 10);
    case S::kQuickStopActive:
      return go(S::kSwitchOnDisabled, 12);
    default:
      return 0;
  }
}

int Cia402StateMachine::quick_stop() noexcept {
  switch (state_) {
    case S::kOperationEnabled:
      return go(S::kQuickStopActive, 11);
    case S::kReadyToSwitchOn:
      return go(S::kSwitchOnDisabled, 7);
    case S::kSwitchedOn:
      return go(S::kSwitchOnDisabled, 10);
    default:
      return 0;
  }
}

}  // namespace ilcan::sim
