// Error frames as Linux SocketCAN reports them (linux/can/error.h): the class bits live in
// the identifier, details and the TX/RX error counters in the payload.
#pragma once

#include <cstdint>
#include <string>

#include "ilcan/drivers/can_frame.hpp"

namespace ilcan::drivers {

//! Error classes (bits of the error frame's id).
enum ErrorClass : std::uint32_t {
  kErrTxTimeout = 0x001,  //!< TX timeout (by netdevice driver)
  kErrLostArb = 0x002,    //!< lost arbitration, bit number in data[0]
  kErrCrtl = 0x004,       //!< controller problems, details in data[1]
  kErrProt = 0x008,       //!< protocol violations, type in data[2], location in data[3]
  kErrTrx = 0x010,        //!< transceiver status in data[4]
  kErrAck = 0x020,        //!< no acknowledge on transmission
  kErrBusOff = 0x040,     //!< bus off
  kErrBusError = 0x080,   //!< bus error (may flood)
  kErrRestarted = 0x100,  //!< controller restarted
  kErrCnt = 0x200,        //!< TX/RX error counters in data[6], data[7] are valid
};

//! Controller status bits (data[1] with kErrCrtl).
enum ErrorCtrl : std::uint8_t {
  kCtrlRxOverflow = 0x01,
  kCtrlTxOverflow = 0x02,
  kCtrlRxWarning = 0x04,
  kCtrlTxWarning = 0x08,
  kCtrlRxPassive = 0x10,
  kCtrlTxPassive = 0x20,
  kCtrlActive = 0x40,
};

//! The bus condition an error frame tells about, worst first.
enum class BusCondition : std::uint8_t { kBusOff, kErrorPassive, kWarning, kActive, kUnknown };

//! What an error frame says, decoded.
struct ErrorFrameInfo {
  std::uint32_t classes = 0;      //!< ErrorClass bits
  std::uint8_t ctrl = 0;          //!< ErrorCtrl bits (data[1])
  std::uint8_t prot_type = 0;     //!< protocol violation type (data[2])
  std::uint8_t prot_location = 0; //!< protocol violation location (data[3])
  std::uint8_t tx_errors = 0;     //!< transmit error counter (data[6])
  std::uint8_t rx_errors = 0;     //!< receive error counter (data[7])
  BusCondition condition = BusCondition::kUnknown;  //!< worst condition named
};

//! Decodes an error frame; noexcept, no allocation. Non-error frames decode to all zeros.
[[nodiscard]] ErrorFrameInfo decode_error_frame(const CanFrame& f) noexcept;

//! Human-readable one-line description, e.g. "bus-off; tx_err=127 rx_err=128".
[[nodiscard]] std::string describe_error_frame(const ErrorFrameInfo& e);

//! Builds an error frame (for the simulated bus and tests).
[[nodiscard]] CanFrame make_error_frame(std::uint32_t classes, std::uint8_t ctrl,
                                        std::uint8_t tx_errors, std::uint8_t rx_errors) noexcept;

}  // namespace ilcan::drivers
