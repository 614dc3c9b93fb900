// CiA 402 device control state machine, device side (CiA 402-2 §"Device control"):
// the states, the transitions 0..16 with their numbers, the controlword commands, and the
// statusword state bits. Pure logic, no CAN, no time: the drive emulator calls it.
//
//   0  start → not ready to switch on              (power-on)
//   1  not ready → switch on disabled              (self-test done)
//   2  switch on disabled → ready to switch on     shutdown           cw & 0x87 == 0x06
//   3  ready → switched on                         switch on          cw & 0x8F == 0x07
//      ready → switched on → operation enabled     switch on + enable cw & 0x8F == 0x0F (3, 4)
//   4  switched on → operation enabled             enable operation   cw & 0x8F == 0x0F
//   5  operation enabled → switched on             disable operation  cw & 0x8F == 0x07
//   6  switched on → ready                         shutdown
//   7  ready → switch on disabled                  disable voltage (cw & 0x82 == 0) or quick stop
//   8  operation enabled → ready                   shutdown
//   9  operation enabled → switch on disabled      disable voltage
//  10  switched on → switch on disabled            disable voltage or quick stop
//  11  operation enabled → quick stop active       quick stop         cw & 0x86 == 0x02
//  12  quick stop active → switch on disabled      quick stop done (0x605A 0..4) or disable voltage
//  13  any → fault reaction active                 fault
//  14  fault reaction active → fault               reaction done
//  15  fault → switch on disabled                  fault reset: rising edge of cw bit 7
//  16  quick stop active → operation enabled       enable operation (0x605A 5..8 only)
// Every other command in a state is ignored (no transition). While bit 7 is set no other
// command is taken (the fault reset command has priority). Switch on (3) needs main voltage.
#pragma once

#include <cstdint>

#include "ilcan/drivers/canopen.hpp"

namespace ilcan::sim {

using drivers::canopen::DriveState;

//! Controlword command (bits 7, 3, 2, 1, 0).
enum class Cia402Command : std::uint8_t {
  kNone,             //!< bit 7 set: only the fault reset edge counts
  kShutdown,         //!< x110
  kSwitchOn,         //!< 0111 (also "disable operation")
  kEnableOperation,  //!< 1111 (also "switch on + enable operation")
  kDisableVoltage,   //!< xx0x
  kQuickStop,        //!< x01x
};

//! Decodes the command bits of a controlword.
[[nodiscard]] constexpr Cia402Command decode_controlword(std::uint16_t cw) noexcept {
  if ((cw & 0x80U) != 0) return Cia402Command::kNone;
  if ((cw & 0x02U) == 0) return Cia402Command::kDisableVoltage;
  if ((cw & 0x04U) == 0) return Cia402Command::kQuickStop;
  if ((cw & 0x01U) == 0) return Cia402Command::kShutdown;
  return (cw & 0x08U) != 0 ? Cia402Command::kEnableOperation : Cia402Command::kSwitchOn;
}

//! Statusword bits 0, 1, 2, 3, 5, 6 of a state (CiA 402 table; bit 5 "quick stop" is set in
//! ready / switched on / operation enabled only).
[[nodiscard]] constexpr std::uint16_t statusword_state_bits(DriveState s) noexcept {
  switch (s) {
    case DriveState::kNotReadyToSwitchOn:
      return 0x0000;
    case DriveState::kSwitchOnDisabled:
      return 0x0040;
    case DriveState::kReadyToSwitchOn:
      return 0x0021;
    case DriveState::kSwitchedOn:
      return 0x0023;
    case DriveState::kOperationEnabled:
      return 0x0027;
    case DriveState::kQuickStopActive:
      return 0x0007;
    case DriveState::kFaultReactionActive:
      return 0x000F;
    case DriveState::kFault:
      return 0x0008;
  }
  return 0;
}

//! The state machine. Each event returns the CiA 402 transition number taken, 0 for none.
class Cia402StateMachine {
 public:
  //! Conditions a controlword is judged under.
  struct Conditions {
    bool main_voltage = true;       //!< switch on (3) needs it
    bool quick_stop_holds = false;  //!< 0x605A is 5..8: quick stop active stays, 16 allowed
    bool fault_reset_works = true;  //!< false: the fault persists, 15 refused
  };

  //! Transition 0: to not ready to switch on; forgets the last controlword.
  int power_on() noexcept;
  //! Transition 1 (in not ready to switch on).
  int self_test_done() noexcept;
  //! A controlword written (SDO or RPDO); the fault reset edge is taken against the previous one.
  int on_controlword(std::uint16_t cw, const Conditions& c) noexcept;
  //! Transition 13 (from every state but fault reaction active and fault).
  int fault() noexcept;
  //! Transition 14 (in fault reaction active).
  int fault_reaction_done() noexcept;
  //! Transition 12 after the quick stop function completed (in quick stop active).
  int quick_stop_done() noexcept;
  //! Disable voltage from the device side (main voltage lost, 0x6007 = 2): 7, 9, 10 or 12.
  int disable_voltage() noexcept;
  //! Quick stop from the device side (0x6007 = 3): 11 in operation enabled, 7 / 10 elsewhere.
  int quick_stop() noexcept;
  //! Puts the machine in s without a transition (a drive that boots in fault).
  void force(DriveState s) noexcept { state_ = s; }

  [[nodiscard]] DriveState state() const noexcept { return state_; }
  //! Last controlword seen [raw].
  [[nodiscard]] std::uint16_t controlword() const noexcept { return last_cw_; }
  //! Number of the last transition taken (0 before any).
  [[nodiscard]] int last_transition() const noexcept { return last_transition_; }

 private:
  int go(DriveState s, int transition) noexcept {
    state_ = s;
    last_transition_ = transition;
    return transition;
  }
  DriveState state_ = DriveState::kNotReadyToSwitchOn;
  std::uint16_t last_cw_ = 0;
  int last_transition_ = 0;
};

}  // namespace ilcan::sim
