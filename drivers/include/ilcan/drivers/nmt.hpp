// CANopen network management (CiA 301): NMT commands, the device-side NMT state change they
// cause, and the SYNC producer with its optional counter.
//
// NMT command frame (id 0x000, 2 bytes): [command specifier, node id]; node 0 addresses every
// node. SYNC frame (id 0x080): no data, or one byte with the counter 1..overflow when the
// producer's 0x1019 "synchronous counter overflow value" is 2..240 (after `overflow` the
// counter starts again at 1).
//
// Everything here except the SyncProducer constructor is noexcept and allocation-free.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string_view>

#include "ilcan/drivers/can_bus.hpp"
#include "ilcan/drivers/can_frame.hpp"
#include "ilcan/drivers/canopen.hpp"

namespace ilcan::drivers::canopen {

//! Node id 0 in an NMT command: every node.
inline constexpr std::uint8_t kNmtAllNodes = 0;

//! The NMT command frame: `000#<cs><node>`.
[[nodiscard]] constexpr CanFrame nmt_frame(NmtCommand command, std::uint8_t node) noexcept {
  CanFrame f;
  f.id = kNmtId;
  f.len = 2;
  f.data[0] = static_cast<std::uint8_t>(command);
  f.data[1] = node;
  return f;
}

//! An NMT command as a device receives it.
struct NmtRequest {
  NmtCommand command = NmtCommand::kStart;  //!< command specifier
  std::uint8_t node = 0;                    //!< addressed node, 0 = all
};

//! True when `cs` is one of the five NMT command specifiers.
[[nodiscard]] constexpr bool valid_nmt_command(std::uint8_t cs) noexcept {
  switch (static_cast<NmtCommand>(cs)) {
    case NmtCommand::kStart:
    case NmtCommand::kStop:
    case NmtCommand::kPreOperational:
    case NmtCommand::kResetNode:
    case NmtCommand::kResetCommunication:
      return true;
  }
  return false;
}

//! Decodes an NMT command frame (id 0, standard, data, 2 bytes, known specifier, node 0..127).
//! Returns false (out untouched) for anything else.
[[nodiscard]] constexpr bool decode_nmt(const CanFrame& f, NmtRequest& out) noexcept {
  if (f.id != kNmtId || f.extended() || f.remote() || f.error() || f.fd() || f.len != 2)
    return false;
  if (!valid_nmt_command(f.data[0]) || f.data[1] > kMaxNodeId) return false;
  out.command = static_cast<NmtCommand>(f.data[0]);
  out.node = f.data[1];
  return true;
}

//! True when the request addresses `node` (directly or as "all nodes").
[[nodiscard]] constexpr bool nmt_addresses(const NmtRequest& r, std::uint8_t node) noexcept {
  return r.node == kNmtAllNodes || r.node == node;
}

//! The device-side NMT state machine (CiA 301 fig. 48): the state after `command`.
//! Reset node / reset communication return kBootUp: the device re-initialises, sends its
//! boot-up message and is then pre-operational. Commands are valid in every state.
[[nodiscard]] constexpr NmtState nmt_next_state(NmtState /*current*/, NmtCommand command) noexcept {
  switch (command) {
    case NmtCommand::kStart:
      return NmtState::kOperational;
    case NmtCommand::kStop:
      return NmtState::kStopped;
    case NmtCommand::kPreOperational:
      return NmtState::kPreOperational;
    case NmtCommand::kResetNode:
    case NmtCommand::kResetCommunication:
      return NmtState::kBootUp;
  }
  return NmtState::kUnknown;
}

//! Name of a command, for messages ("start", "reset communication", ...).
[[nodiscard]] constexpr std::string_view to_string(NmtCommand c) noexcept {
  switch (c) {
    case NmtCommand::kStart:
      return "start";
    case NmtCommand::kStop:
      return "stop";
    case NmtCommand::kPreOperational:
      return "enter pre-operational";
    case NmtCommand::kResetNode:
      return "reset node";
    case NmtCommand::kResetCommunication:
      return "reset communication";
  }
  return "invalid";
}

//! Sends one NMT command on interface `iface`; the bus status (kOk when queued).
[[nodiscard]] BusStatus send_nmt(CanBus& bus, std::size_t iface, NmtCommand command,
                                 std::uint8_t node) noexcept;

// --- SYNC ---------------------------------------------------------------------------------

//! True for a SYNC frame (id 0x080, standard, data, 0 or 1 byte).
[[nodiscard]] constexpr bool is_sync(const CanFrame& f) noexcept {
  return f.id == kSyncId && !f.extended() && !f.remote() && !f.error() && !f.fd() && f.len <= 1;
}
//! The counter of a SYNC frame; 0 when it carries none.
[[nodiscard]] constexpr std::uint8_t sync_counter(const CanFrame& f) noexcept {
  return f.len >= 1 ? f.data[0] : std::uint8_t{0};
}

//! The SYNC producer of one bus. Without a counter every SYNC is `080#`; with overflow value
//! m (2..240) the n-th SYNC carries ((n-1) mod m) + 1, i.e. 1, 2, ..., m, 1, 2, ...
class SyncProducer {
 public:
  //! counter_overflow: 0x1019 value, 0 = no counter, else 2..240.
  //! @throws std::invalid_argument for 1 or 241..255 (reserved by CiA 301).
  explicit SyncProducer(std::uint8_t counter_overflow = 0);

  //! The SYNC frame for this cycle; advances the counter.
  [[nodiscard]] CanFrame next() noexcept {
    CanFrame f;
    f.id = kSyncId;
    if (overflow_ != 0) {
      counter_ = counter_ >= overflow_ ? std::uint8_t{1} : static_cast<std::uint8_t>(counter_ + 1);
      f.len = 1;
      f.data[0] = counter_;
    }
    ++sent_;
    return f;
  }
  //! next() and send it on `iface`. On a refused frame the counter is not advanced, so the
  //! counter sequence on the wire stays gap-free.
  [[nodiscard]] BusStatus send(CanBus& bus, std::size_t iface) noexcept;

  //! The next SYNC carries counter 1 again (CiA 301: on NMT start of the producer).
  void reset() noexcept { counter_ = 0; }
  //! Counter of the last SYNC produced; 0 before the first one or without a counter.
  [[nodiscard]] std::uint8_t counter() const noexcept { return counter_; }
  //! The 0x1019 value (0 = no counter).
  [[nodiscard]] std::uint8_t counter_overflow() const noexcept { return overflow_; }
  //! SYNC frames produced so far (refused sends not counted).
  [[nodiscard]] std::uint64_t produced() const noexcept { return sent_; }

 private:
  std::uint8_t overflow_ = 0;  //!< 0x1019 value
  std::uint8_t counter_ = 0;   //!< last counter produced
  std::uint64_t sent_ = 0;     //!< frames produced
};

}  // namespace ilcan::drivers::canopen
