// Heartbeat (CiA 301 §7.2.8.3.2): the producer frame, and a consumer that watches several nodes.
//
// Heartbeat frame, id 0x700 + node, 1 byte: the NMT state (0x00 boot-up, 0x04 stopped,
// 0x05 operational, 0x7F pre-operational). The boot-up message is the first heartbeat after
// a (re)initialisation; during operation it means the node has reset.
//
// The consumer, per node: the last state, when it was last heard, and "lost" once it has been
// silent for longer than its timeout. Timing uses the caller's clock: on_frame() notes a
// heartbeat, the next poll(now) stamps it (RxFrame::t_ns is a kernel CLOCK_REALTIME stamp on
// SocketCAN, so it is not compared with now). A node is timed from its first heartbeat, as
// CiA 301 says, or from arm(now) for nodes that must appear at all.
//
// add() is configure time (allocates, throws); on_frame(), poll() and the queries are noexcept
// and allocation-free; describe() allocates.
#pragma once

#include <cstddef>
#include <cstdint>
#include <limits>
#include <span>
#include <string>
#include <vector>

#include "ilcan/drivers/can_bus.hpp"
#include "ilcan/drivers/can_frame.hpp"
#include "ilcan/drivers/canopen.hpp"

namespace ilcan::drivers::canopen {

//! "Never" [ns].
inline constexpr std::int64_t kHeartbeatNever = std::numeric_limits<std::int64_t>::min();

//! The heartbeat frame of node in state s: `7xx#ss`.
[[nodiscard]] constexpr CanFrame heartbeat_frame(std::uint8_t node, NmtState s) noexcept {
  CanFrame f;
  f.id = heartbeat_id(node);
  f.len = 1;
  f.data[0] = static_cast<std::uint8_t>(s);
  return f;
}
//! The boot-up message of node: `7xx#00`.
[[nodiscard]] constexpr CanFrame boot_up_frame(std::uint8_t node) noexcept {
  return heartbeat_frame(node, NmtState::kBootUp);
}
//! True when f is a heartbeat (standard data frame 0x701..0x77F, 1 byte); node and state out.
[[nodiscard]] constexpr bool decode_heartbeat(const CanFrame& f, std::uint8_t& node,
                                              NmtState& state) noexcept {
  if (f.extended() || f.remote() || f.error() || f.fd() || f.len != 1) return false;
  if (f.id <= 0x700U || f.id > 0x700U + kMaxNodeId) return false;
  const std::uint8_t s = f.data[0] & 0x7FU;  // bit 7 is the node-guarding toggle
  switch (static_cast<NmtState>(s)) {
    case NmtState::kBootUp:
    case NmtState::kStopped:
    case NmtState::kOperational:
    case NmtState::kPreOperational:
      break;
    default:
      return false;
  }
  node = static_cast<std::uint8_t>(f.id - 0x700U);
  state = static_cast<NmtState>(s);
  return true;
}

//! What one poll() found, over all nodes.
struct HeartbeatEvents {
  std::uint8_t lost = 0;           //!< nodes declared lost in this poll
  std::uint8_t recovered = 0;      //!< lost nodes heard again
  std::uint8_t boot_ups = 0;       //!< boot-up messages since the last poll
  std::uint8_t state_changes = 0;  //!< nodes whose reported state changed
  [[nodiscard]] constexpr bool any() const noexcept {
    return lost != 0 || recovered != 0 || boot_ups != 0 || state_changes != 0;
  }
};

//! One watched node.
struct HeartbeatNode {
  std::size_t iface = 0;                    //!< interface index
  std::uint8_t node = 0;                    //!< node id
  std::int64_t timeout_ns = 0;              //!< consumer heartbeat time [ns]
  NmtState state = NmtState::kUnknown;      //!< last state reported (kUnknown: never heard)
  std::int64_t last_ns = kHeartbeatNever;   //!< poll time of the last heartbeat [ns]
  std::int64_t armed_ns = kHeartbeatNever;  //!< arm() time [ns] (timing before the first beat)
  bool lost = false;                        //!< silent for longer than timeout_ns
  std::int64_t silent_ns = 0;               //!< time since last heard (or armed), last poll [ns]
  std::uint32_t boot_ups = 0;               //!< boot-up messages seen
  std::uint32_t losses = 0;                 //!< times declared lost
  std::uint64_t beats = 0;                  //!< heartbeats seen
  // Noted by on_frame(), taken by poll():
  bool heard = false;
  NmtState heard_state = NmtState::kUnknown;
  std::uint8_t heard_boot_ups = 0;
};

class HeartbeatConsumer {
 public:
  HeartbeatConsumer() = default;
  //! Reserves room for `capacity` nodes (configure time).
  explicit HeartbeatConsumer(std::size_t capacity) { nodes_.reserve(capacity); }

  //! Watches node on iface with timeout_ns [ns]; returns its index in nodes().
  //! @throws std::invalid_argument for a node id outside 1..127, a timeout <= 0, a node
  //! already watched.
  std::size_t add(std::size_t iface, std::uint8_t node, std::int64_t timeout_ns);

  //! Starts timing every node now, heard or not (a node that never sends is then lost after
  //! its timeout).
  void arm(std::int64_t now_ns) noexcept;
  //! Notes a heartbeat or boot-up of a watched node; returns true when it was one.
  bool on_frame(const RxFrame& rx) noexcept;
  //! Stamps what on_frame() noted with now_ns and checks the timeouts.
  HeartbeatEvents poll(std::int64_t now_ns) noexcept;

  [[nodiscard]] std::span<const HeartbeatNode> nodes() const noexcept { return nodes_; }
  //! The watched node, or nullptr.
  [[nodiscard]] const HeartbeatNode* find(std::size_t iface, std::uint8_t node) const noexcept;
  //! Number of nodes currently lost.
  [[nodiscard]] std::size_t lost_count() const noexcept;
  //! True when every node has been heard and none is lost.
  [[nodiscard]] bool all_alive() const noexcept;

  //! e.g. "node 3: heartbeat lost: silent for 250 ms (timeout 150 ms), last state operational";
  //! with a bus of several interfaces, "node 3 on can1: ...".
  [[nodiscard]] std::string describe(std::size_t i, const CanBus* bus = nullptr) const;

 private:
  std::vector<HeartbeatNode> nodes_;
};

}  // namespace ilcan::drivers::canopen
