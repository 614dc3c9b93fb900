// EMCY (emergency) codes the emulators raise and the error register (0x1001) bits that go
// with them (CiA 301 §7.2.7, CiA 402 annex). Frame: code U16 LE, error register U8, 5 bytes
// manufacturer-specific (zero here), on 0x080 + node.
#pragma once

#include <cstdint>

namespace ilcan::sim::emcy {

// --- Error codes ------------------------------------------------------------------------------
inline constexpr std::uint16_t kNoError = 0x0000;         //!< error reset / no error
inline constexpr std::uint16_t kGeneric = 0x1000;         //!< generic error
inline constexpr std::uint16_t kOverCurrent = 0x2310;     //!< continuous over-current (motor side)
inline constexpr std::uint16_t kUnderVoltage = 0x3220;    //!< DC link under-voltage
inline constexpr std::uint16_t kDeviceHardware = 0x5000;  //!< device hardware
inline constexpr std::uint16_t kCommunication = 0x8100;   //!< communication (NMT left operational)
inline constexpr std::uint16_t kCanOverrun = 0x8110;      //!< CAN overrun (objects lost)
inline constexpr std::uint16_t kHeartbeat = 0x8130;       //!< life guard / heartbeat error
inline constexpr std::uint16_t kPdoLength = 0x8210;       //!< PDO not processed: length error
inline constexpr std::uint16_t kPdoLengthExceeded = 0x8220;  //!< PDO length exceeded
inline constexpr std::uint16_t kRpdoTimeout = 0x8250;        //!< RPDO timeout (deadline 0x14xx:05)
inline constexpr std::uint16_t kFollowingError = 0x8611;     //!< following error (CiA 402)

// --- Error register bits (0x1001) -------------------------------------------------------------
inline constexpr std::uint8_t kRegGeneric = 0x01;        //!< any error (set with every other bit)
inline constexpr std::uint8_t kRegCurrent = 0x02;        //!< current
inline constexpr std::uint8_t kRegVoltage = 0x04;        //!< voltage
inline constexpr std::uint8_t kRegTemperature = 0x08;    //!< temperature
inline constexpr std::uint8_t kRegCommunication = 0x10;  //!< communication (overrun, heartbeat)
inline constexpr std::uint8_t kRegProfile = 0x20;        //!< device profile specific
inline constexpr std::uint8_t kRegManufacturer = 0x80;   //!< manufacturer specific

//! Error register value for an error code: generic plus the class of the code's group.
[[nodiscard]] constexpr std::uint8_t register_for(std::uint16_t code) noexcept {
  if (code == kNoError) return 0;
  switch (code >> 12) {
    case 0x2:
      return kRegGeneric | kRegCurrent;
    case 0x3:
      return kRegGeneric | kRegVoltage;
    case 0x4:
      return kRegGeneric | kRegTemperature;
    case 0x8:
      // 0x81xx communication, 0x82xx protocol; the rest of 0x8xxx is monitoring (CiA 402).
      return ((code >> 8) == 0x81 || (code >> 8) == 0x82) ? (kRegGeneric | kRegCommunication)
                                                          : (kRegGeneric | kRegProfile);
    case 0xF:
      return kRegGeneric | kRegManufacturer;
    default:
      return kRegGeneric;
  }
}

}  // namespace ilcan::sim::emcy
