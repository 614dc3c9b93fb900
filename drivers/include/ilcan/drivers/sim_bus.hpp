// In-process simulated CAN: several buses, many nodes, virtual time, bit-for-bit repeatable.
//
// A SimNetwork owns N buses and a virtual clock [ns]. Each node attaches a SimPort (a CanBus)
// connected to one or several buses: a controller to all, a drive to its own. The model:
//   - send() queues frames in the port's TX queue of that bus (FIFO, like a SocketCAN socket:
//     a port's frames leave in the order sent). A full queue refuses with kNoBuffers.
//   - When a bus is idle and frames are pending, the heads of all ports' queues arbitrate: the
//     lowest arbitration field wins (the wire order of id, RTR/SRR, IDE: a standard frame beats
//     an extended one with the same base id, a data frame its remote twin, a classic frame an
//     FD frame); equal fields go to the earlier attached port.
//   - The winner occupies the bus for its wire time (bus_load.hpp: exact stuffed length for
//     classic frames, worst case for FD), then every OTHER port on the bus receives it with
//     t_ns = end of its EOF field (start + wire time - 3-bit intermission); a port attached
//     with tx_echo also gets its own frame back with tx_echo = true. The next frame starts
//     after the intermission, so back-to-back frames are exactly one wire time apart.
//   - Frames sent at virtual time t compete from t on; a frame on the bus is never pre-empted.
//     advance_to(t) handles every event at times <= t, so a frame sent after it, still at t,
//     can no longer join an arbitration that happened at t.
//   - Not modelled: acknowledgement (a port alone on a bus still sends), error counters and
//     bus-off, bit timing inside a frame (SOF to EOF is one event).
// Injection (seeded, per bus, two draws per frame so the sequence only depends on the seed and
// the traffic):
//   - loss: the frame goes over the bus but no other port receives it; each of them counts it
//     in rx_dropped (the sender's echo still arrives, as its transmission completed).
//   - bus error: the frame is destroyed at the end of its ACK delimiter (as a CRC error is
//     signalled); an error frame (kError, id = kErrProt | kErrBusError = 0x088, len 8) reaches
//     every port on the bus, sender included, at the end of the error delimiter, and the bus
//     is busy for the error sequence (error flag 6 + superposed flags 6 + delimiter 8 +
//     intermission 3 bits). The sender retransmits (unless its port is one-shot, as
//     CAN_CTRLMODE_ONE_SHOT), contending again at once.
// Receive queues are rings of fixed capacity, one per port for all its interfaces, in time
// order; a full ring drops the new frame and counts it in rx_dropped of its interface.
//
// Threading: single-threaded by design. A network and its ports are used from one thread (the
// lockstep loop that also steps the plant); there are no locks and no atomics.
// Configure-time calls (add_bus, attach) allocate and throw std::invalid_argument with what was
// expected and found. Real-time calls (send, receive, advance_to, ...) are noexcept and never
// allocate; tests/drivers_alloc proves it.
#pragma once

#include <cstddef>
#include <cstdint>
#include <limits>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "ilcan/drivers/bus_load.hpp"
#include "ilcan/drivers/can_bus.hpp"
#include "ilcan/drivers/can_frame.hpp"

namespace ilcan::drivers {

//! Virtual time that never comes [ns].
inline constexpr std::int64_t kSimNever = std::numeric_limits<std::int64_t>::max();
//! Bus index that names no bus.
inline constexpr std::size_t kSimNoBus = std::numeric_limits<std::size_t>::max();

//! One simulated bus.
struct SimBusConfig {
  std::string name = "sim0";       //!< interface name, unique in the network ("sim0", "can1")
  BusTiming timing{};              //!< bit rates [bit/s]; fd_data_bitrate != 0 makes an FD bus
  double loss_probability = 0.0;   //!< chance a frame is lost for every receiver, 0..1
  double error_probability = 0.0;  //!< chance a frame is destroyed by a bus error, 0..1
};

//! One node's connection to the network.
struct SimPortConfig {
  std::vector<std::size_t> buses;  //!< network bus indices; interface i of the port is buses[i]
  std::size_t rx_capacity = 1024;  //!< receive ring, all interfaces together [frames]
  std::size_t tx_capacity = 10;    //!< TX queue per interface [frames] (Linux txqueuelen: 10)
  bool tx_echo = false;            //!< receive own transmissions back, with tx_echo = true
  bool one_shot = false;           //!< drop (do not retransmit) a frame hit by a bus error
};

//! What happened on one bus so far.
struct SimBusStats {
  std::uint64_t frames = 0;      //!< frames transmitted to the end (lost ones included)
  std::uint64_t lost = 0;        //!< frames lost by loss injection
  std::uint64_t bus_errors = 0;  //!< frames destroyed by a bus error
  std::int64_t busy_ns = 0;      //!< time the bus was busy, frames and error sequences [ns]
};

class SimNetwork;
namespace detail {
struct SimState;
struct SimPortState;
}  // namespace detail

//! A node's view of the simulated network: a CanBus over the buses it is attached to.
//! Owned by its SimNetwork, valid as long as the network. All calls noexcept, no allocation.
class SimPort final : public CanBus {
 public:
  [[nodiscard]] std::size_t interface_count() const noexcept override;
  [[nodiscard]] std::string_view interface_name(std::size_t i) const noexcept override;
  [[nodiscard]] bool fd_capable(std::size_t i) const noexcept override;
  //! kInvalid for a bad interface, an FD frame on a classic bus, an error frame (inject errors
  //! with SimBusConfig or SimNetwork::inject_bus_error), a remote FD frame, a bad length or id;
  //! kNoBuffers (counted in tx_enobufs) when the TX queue is full.
  SendResult send(std::size_t iface, std::span<const CanFrame> frames) noexcept override;
  //! Oldest first; counts rx_frames and rx_error_frames as frames are taken.
  std::size_t receive(std::span<RxFrame> out) noexcept override;
  [[nodiscard]] const BusCounters& counters(std::size_t i) const noexcept override;

  //! Index of this port in attach order.
  [[nodiscard]] std::size_t index() const noexcept;
  //! Network bus index of interface i (kSimNoBus for a bad index).
  [[nodiscard]] std::size_t bus_of(std::size_t i) const noexcept;
  //! Frames waiting in the TX queue of interface i (the one on the bus included) [frames].
  [[nodiscard]] std::size_t tx_pending(std::size_t i) const noexcept;
  //! Frames waiting in the receive ring [frames].
  [[nodiscard]] std::size_t rx_pending() const noexcept;

  ~SimPort() override;

 private:
  friend class SimNetwork;
  SimPort(detail::SimState& net, detail::SimPortState& state) noexcept;
  detail::SimState* net_;
  detail::SimPortState* state_;
};

//! The simulated buses, their nodes and the virtual clock.
class SimNetwork {
 public:
  //! seed drives loss and error injection; the same seed and traffic give the same run.
  explicit SimNetwork(std::uint64_t seed = 1);
  ~SimNetwork();
  SimNetwork(const SimNetwork&) = delete;
  SimNetwork& operator=(const SimNetwork&) = delete;

  //! Adds a bus; returns its index. @throws std::invalid_argument for an empty or duplicate
  //! name, a zero bit rate, a probability outside 0..1.
  std::size_t add_bus(SimBusConfig config);

  //! Attaches a node; the port lives as long as the network. @throws std::invalid_argument for
  //! no bus, an unknown or repeated bus index, more than 256 buses, a zero capacity.
  SimPort& attach(const SimPortConfig& config);

  //! Indices of all buses (for a controller that attaches to every bus).
  [[nodiscard]] std::vector<std::size_t> all_buses() const;

  //! Runs every bus up to virtual time t_ns [ns]: starts, delivers and ends frames in time
  //! order (ties: lower bus index first). A time in the past does nothing.
  void advance_to(std::int64_t t_ns) noexcept;
  //! advance_to(now_ns() + dt_ns).
  void advance_by(std::int64_t dt_ns) noexcept;
  //! Virtual time [ns].
  [[nodiscard]] std::int64_t now_ns() const noexcept;
  //! Time of the next start, delivery or end of a frame on any bus [ns]; kSimNever if none.
  [[nodiscard]] std::int64_t next_event_ns() const noexcept;
  //! True when no bus carries a frame and no frame is pending.
  [[nodiscard]] bool idle() const noexcept;

  //! The next frame to start on bus b is destroyed by a bus error (deterministic injection).
  void inject_bus_error(std::size_t b) noexcept;

  [[nodiscard]] std::size_t bus_count() const noexcept;
  //! Configuration of bus b (b < bus_count()).
  [[nodiscard]] const SimBusConfig& bus_config(std::size_t b) const noexcept;
  //! Statistics of bus b (a zero block for a bad index).
  [[nodiscard]] const SimBusStats& bus_stats(std::size_t b) const noexcept;
  [[nodiscard]] std::size_t port_count() const noexcept;
  //! Port p in attach order (p < port_count()).
  [[nodiscard]] SimPort& port(std::size_t p) noexcept;

 private:
  std::unique_ptr<detail::SimState> state_;
  std::vector<std::unique_ptr<SimPort>> ports_;
};

}  // namespace ilcan::drivers
