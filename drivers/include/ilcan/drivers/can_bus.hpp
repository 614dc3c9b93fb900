// The one interface the rest of ilcan uses to reach CAN: several interfaces at once,
// non-blocking batched send and receive, receive timestamps, counted (never fatal) overload.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <string_view>

#include "ilcan/drivers/can_frame.hpp"

namespace ilcan::drivers {

//! Result of a real-time bus call. Never thrown; overload is counted, not fatal.
enum class BusStatus : std::uint8_t {
  kOk,          //!< everything requested was done
  kWouldBlock,  //!< nothing (more) to receive, or the TX queue is full (EAGAIN) — try later
  kNoBuffers,   //!< the kernel TX queue is full (ENOBUFS) — frames not sent, counted
  kDown,        //!< the interface is down or gone (ENETDOWN, ENODEV, ENXIO)
  kInvalid,     //!< bad argument: unknown interface index, FD frame on a classic link, ...
  kError,       //!< any other OS error (errno in BusCounters::last_errno)
};

//! Name of a status, for messages.
[[nodiscard]] constexpr std::string_view to_string(BusStatus s) noexcept {
  switch (s) {
    case BusStatus::kOk: return "ok";
    case BusStatus::kWouldBlock: return "would block";
    case BusStatus::kNoBuffers: return "no buffers (ENOBUFS)";
    case BusStatus::kDown: return "interface down";
    case BusStatus::kInvalid: return "invalid argument";
    case BusStatus::kError: return "OS error";
  }
  return "?";
}

//! A received frame with where and when it arrived.
struct RxFrame {
  CanFrame frame;               //!< the frame
  std::int64_t t_ns = 0;        //!< receive time [ns]: kernel timestamp (CLOCK_REALTIME) or virtual time
  std::uint8_t iface = 0;       //!< index of the interface it arrived on
  bool tx_echo = false;         //!< our own transmission echoed back (candump's " T")
};

//! Counters per interface; monotonically increasing, read at any time.
struct BusCounters {
  std::uint64_t tx_frames = 0;     //!< frames handed to the bus
  std::uint64_t rx_frames = 0;     //!< frames received (error frames included)
  std::uint64_t rx_error_frames = 0;  //!< error frames received
  std::uint64_t tx_enobufs = 0;    //!< send attempts refused with ENOBUFS
  std::uint64_t tx_eagain = 0;     //!< send attempts refused with EAGAIN
  std::uint64_t rx_dropped = 0;    //!< frames the kernel dropped for us (SO_RXQ_OVFL) or lost in sim
  std::uint64_t os_errors = 0;     //!< other OS errors
  int last_errno = 0;              //!< errno of the last OS error
};

//! Outcome of a batched send.
struct SendResult {
  std::size_t sent = 0;               //!< frames accepted, in order, from the front
  BusStatus status = BusStatus::kOk;  //!< why the rest were not
};

//! A set of CAN interfaces. Implementations: SocketCanBus (Linux), SimBus (in-process).
//! Every call is non-blocking, noexcept and allocation-free.
class CanBus {
 public:
  virtual ~CanBus() = default;
  CanBus() = default;
  CanBus(const CanBus&) = delete;
  CanBus& operator=(const CanBus&) = delete;

  //! Number of interfaces this bus object owns.
  [[nodiscard]] virtual std::size_t interface_count() const noexcept = 0;
  //! Name of interface i ("can0", "vcan1", "sim0"); empty for a bad index.
  [[nodiscard]] virtual std::string_view interface_name(std::size_t i) const noexcept = 0;
  //! True when interface i carries CAN FD frames.
  [[nodiscard]] virtual bool fd_capable(std::size_t i) const noexcept = 0;

  //! Queues frames on interface iface, in order; stops at the first refused frame.
  virtual SendResult send(std::size_t iface, std::span<const CanFrame> frames) noexcept = 0;

  //! Moves up to out.size() received frames (all interfaces) into out; returns how many.
  //! Returns 0 when nothing is waiting; never blocks.
  virtual std::size_t receive(std::span<RxFrame> out) noexcept = 0;

  //! Counters of interface i (a zero block for a bad index).
  [[nodiscard]] virtual const BusCounters& counters(std::size_t i) const noexcept = 0;
};

}  // namespace ilcan::drivers
