// CANopen emergency messages (CiA 301 §7.2.7; codes of CiA 301 table 21 and CiA 402).
//
// EMCY frame, id 0x080 + node (node 1..127; 0x080 itself is SYNC), 8 bytes:
//   [0..1] error code (LE U16)  [2] error register (0x1001)  [3..7] manufacturer-specific bytes
// Error code 0x0000 is "error reset or no error": the device left the error condition.
//
// decode_emcy / encode_emcy and the text lookups are noexcept and allocation-free (safe on the
// real-time path); describe_emcy() allocates (log and configure time).
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <string_view>

#include "ilcan/drivers/can_frame.hpp"
#include "ilcan/drivers/canopen.hpp"

namespace ilcan::drivers::canopen {

//! Error codes ilcan names in code (CiA 301 table 21, CiA 402).
enum EmcyCode : std::uint16_t {
  kEmcyNoError = 0x0000,            //!< error reset or no error
  kEmcyGeneric = 0x1000,            //!< generic error
  kEmcyOverCurrent = 0x2310,        //!< continuous over-current, device output side
  kEmcyShortCircuit = 0x2320,       //!< short circuit / earth leakage, output side
  kEmcyOverVoltage = 0x3210,        //!< DC link over-voltage
  kEmcyUnderVoltage = 0x3220,       //!< DC link under-voltage
  kEmcyDeviceOverTemp = 0x4210,     //!< excess device temperature
  kEmcyDriveOverTemp = 0x4310,      //!< excess drive (motor) temperature
  kEmcyEeprom = 0x5530,             //!< non-volatile data memory (EEPROM) error
  kEmcyParameter = 0x6320,          //!< parameter error
  kEmcyEncoder = 0x7305,            //!< incremental sensor 1 fault
  kEmcyCanOverrun = 0x8110,         //!< CAN overrun, objects lost
  kEmcyCanErrorPassive = 0x8120,    //!< CAN controller in error passive mode
  kEmcyHeartbeat = 0x8130,          //!< life guard or heartbeat error
  kEmcyBusOffRecovered = 0x8140,    //!< recovered from bus-off
  kEmcyCanIdCollision = 0x8150,     //!< CAN-ID collision
  kEmcyPdoLength = 0x8210,          //!< PDO not processed due to length error
  kEmcyPdoLengthExceeded = 0x8220,  //!< PDO length exceeded
  kEmcyRpdoTimeout = 0x8250,        //!< RPDO timeout
  kEmcyFollowingError = 0x8611,     //!< following error
  kEmcyManufacturer = 0xFF00,       //!< device-specific (manufacturer) error
};

//! Bits of the error register (0x1001, EMCY byte 2).
enum ErrorRegisterBit : std::uint8_t {
  kErrRegGeneric = 0x01,
  kErrRegCurrent = 0x02,
  kErrRegVoltage = 0x04,
  kErrRegTemperature = 0x08,
  kErrRegCommunication = 0x10,
  kErrRegProfile = 0x20,  //!< device profile specific
  kErrRegReserved = 0x40,
  kErrRegManufacturer = 0x80,
};

//! One emergency message.
struct Emcy {
  std::uint8_t node = 0;                 //!< producer node id 1..127
  std::uint16_t code = 0;                //!< error code (0 = error reset / no error)
  std::uint8_t error_register = 0;       //!< 0x1001 at the time of the error
  std::array<std::uint8_t, 5> vendor{};  //!< manufacturer-specific bytes

  //! True for code 0x0000: the device reports that its errors are cleared.
  [[nodiscard]] constexpr bool is_reset() const noexcept { return code == kEmcyNoError; }
  friend constexpr bool operator==(const Emcy&, const Emcy&) noexcept = default;
};

enum class EmcyStatus : std::uint8_t {
  kOk,           //!< a complete 8-byte EMCY
  kShort,        //!< 3..7 bytes: decoded, missing manufacturer bytes read as 0
  kWrongLength,  //!< fewer than 3 bytes: nothing decoded
  kNotEmcy,      //!< not an EMCY frame (id outside 0x081..0x0FF, remote, extended, FD, error)
};

//! True when f has an EMCY id (0x081..0x0FF, standard, data, classic).
[[nodiscard]] constexpr bool is_emcy(const CanFrame& f) noexcept {
  return !f.extended() && !f.remote() && !f.error() && !f.fd() && f.id > kSyncId &&
         f.id <= kSyncId + kMaxNodeId;
}

//! Decodes an EMCY frame into out (untouched unless kOk or kShort).
[[nodiscard]] EmcyStatus decode_emcy(const CanFrame& f, Emcy& out) noexcept;
//! The EMCY frame of e (id 0x080 + e.node, 8 bytes).
[[nodiscard]] CanFrame encode_emcy(const Emcy& e) noexcept;

//! Text of an error code: the specific code when known ("CAN overrun (objects lost)"), else
//! the class it falls in ("current, device output side", "voltage", "monitoring", ...).
[[nodiscard]] std::string_view emcy_code_text(std::uint16_t code) noexcept;
//! Names of the set error register bits, e.g. "generic, current"; "none" for 0.
[[nodiscard]] std::string error_register_text(std::uint8_t reg);
//! One line, e.g. "node 3: EMCY 0x2310 continuous over-current (device output side),
//! error register 0x03 (generic, current), vendor 01 02 03 04 05".
[[nodiscard]] std::string describe_emcy(const Emcy& e);

}  // namespace ilcan::drivers::canopen
