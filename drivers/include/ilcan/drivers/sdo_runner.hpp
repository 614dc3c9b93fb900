// Configure-time CANopen exchanges that run to completion: SDO transfers, NMT commands and
// "wait for this frame", over any CanBus, given a clock that can let time pass.
//
// The same code boots drives on SocketCAN (wall_clock: the monotonic clock and short sleeps) and
// on a SimNetwork (sim_clock: advances virtual time and steps the emulators), so a boot sequence
// tested in simulation is the one that runs on the robot.
//
// The runner owns the bus's receive side while it runs: every received frame goes to the SDO
// transfer in progress, to a pending wait_for(), into the EMCY log (last_emcy) and to the
// observer (e.g. a HeartbeatConsumer), so no heartbeat, boot-up or EMCY is lost during boot.
//
// Everything here allocates and throws; it is not for the real-time path. Errors name the node,
// the object (index:sub) and what was expected:
//   "node 3: SDO upload 0x6061:00 timed out after 100 ms (no response)"
//   "node 3: SDO download 0x1017:00 aborted by the device: 0x06090030 invalid value for ..."
#pragma once

#include <array>
#include <concepts>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "ilcan/drivers/can_bus.hpp"
#include "ilcan/drivers/canopen.hpp"
#include "ilcan/drivers/emcy.hpp"
#include "ilcan/drivers/sdo_client.hpp"

namespace ilcan::drivers {
class SimNetwork;
}

namespace ilcan::drivers::canopen {

//! How configure-time code lets time pass.
struct BusClock {
  //! Time now [ns] (monotonic or virtual).
  std::function<std::int64_t()> now;
  //! Lets time pass up to until_ns [ns] — sleeps, or advances virtual time and steps the
  //! emulators. May return earlier (the caller loops); returns at once when until_ns <= now().
  std::function<void(std::int64_t until_ns)> wait;
};

//! CLOCK_MONOTONIC; wait() sleeps at most poll_ns [ns] at a time (a receive check in between).
[[nodiscard]] BusClock wall_clock(std::int64_t poll_ns = 200'000);
//! The network's virtual clock; wait() advances it by at most step_ns [ns] at a time and then
//! calls step(now_ns) (step the device emulators: read their ports, answer, run their timers).
[[nodiscard]] BusClock sim_clock(SimNetwork& net,
                                 std::function<void(std::int64_t now_ns)> step = {},
                                 std::int64_t step_ns = 100'000);

//! An SDO transfer that did not complete; what() is SdoClient::describe().
class SdoTransferError : public std::runtime_error {
 public:
  //! attempts > 1: the message says how many requests went unanswered.
  explicit SdoTransferError(const SdoClient& c, int attempts = 1);
  [[nodiscard]] std::uint8_t node() const noexcept { return node_; }
  [[nodiscard]] std::size_t iface() const noexcept { return iface_; }
  [[nodiscard]] std::uint16_t index() const noexcept { return index_; }
  [[nodiscard]] std::uint8_t subindex() const noexcept { return sub_; }
  [[nodiscard]] SdoDirection direction() const noexcept { return direction_; }
  [[nodiscard]] SdoStatus status() const noexcept { return status_; }
  [[nodiscard]] SdoError error() const noexcept { return error_; }
  //! Abort code sent or received.
  [[nodiscard]] std::uint32_t abort_code() const noexcept { return abort_code_; }

 private:
  std::uint8_t node_;
  std::size_t iface_;
  std::uint16_t index_;
  std::uint8_t sub_;
  SdoDirection direction_;
  SdoStatus status_;
  SdoError error_;
  std::uint32_t abort_code_;
};

//! Name of an integer type as CANopen writes it ("U16", "I8"), for messages.
template <std::integral T>
[[nodiscard]] constexpr const char* canopen_type_name() noexcept {
  if constexpr (std::is_signed_v<T>) {
    return sizeof(T) == 1 ? "I8" : sizeof(T) == 2 ? "I16" : sizeof(T) == 4 ? "I32" : "I64";
  } else {
    return sizeof(T) == 1 ? "U8" : sizeof(T) == 2 ? "U16" : sizeof(T) == 4 ? "U32" : "U64";
  }
}

//! Runs configure-time exchanges over one CanBus.
class SdoRunner {
 public:
  using FrameObserver = std::function<void(const RxFrame&)>;

  //! observer sees every frame received while the runner works (SDO responses included).
  SdoRunner(CanBus& bus, BusClock clock, FrameObserver observer = {});
  ~SdoRunner();
  SdoRunner(const SdoRunner&) = delete;
  SdoRunner& operator=(const SdoRunner&) = delete;

  //! Retries after a timeout (no response): an upload, and a download of at most 4 bytes
  //! (expedited), start over up to n more times; 0 = none (the default). A lost frame then
  //! costs one timeout, not the boot. An abort by the device is never retried. After a transfer
  //! that needed a retry the runner lets one more timeout pass, receiving: a late answer to
  //! the timed-out request is dropped there instead of being taken for the next transfer's
  //! (which then aborted: "response for 0x1403:01 expected, found 0x1402:01").
  void set_retries(int n) noexcept { retries_ = n < 0 ? 0 : n; }
  [[nodiscard]] int retries() const noexcept { return retries_; }
  //! Transfers that timed out and were started again, since the runner began.
  [[nodiscard]] std::uint64_t retried() const noexcept { return retried_; }
  //! Reads index:sub of node (at most max_bytes). @throws SdoTransferError.
  std::vector<std::uint8_t> upload(std::size_t iface, std::uint8_t node, std::uint16_t index,
                                   std::uint8_t sub, std::int64_t timeout_ns = kSdoDefaultTimeoutNs,
                                   std::size_t max_bytes = 4096);
  //! Writes data to index:sub of node. @throws SdoTransferError.
  void download(std::size_t iface, std::uint8_t node, std::uint16_t index, std::uint8_t sub,
                std::span<const std::uint8_t> data, std::int64_t timeout_ns = kSdoDefaultTimeoutNs);

  //! Reads an integer object. @throws SdoTransferError, or std::runtime_error when the device
  //! indicates a size other than sizeof(T) ("... returned 2 bytes, expected 1 (I8)").
  template <std::integral T>
  T upload_value(std::size_t iface, std::uint8_t node, std::uint16_t index, std::uint8_t sub,
                 std::int64_t timeout_ns = kSdoDefaultTimeoutNs) {
    const std::vector<std::uint8_t> b = upload(iface, node, index, sub, timeout_ns, 8);
    check_size(iface, node, index, sub, b.size(), sizeof(T), canopen_type_name<T>());
    std::make_unsigned_t<T> u = 0;
    for (std::size_t i = 0; i < sizeof(T); ++i)
      u = static_cast<std::make_unsigned_t<T>>(
          u | (static_cast<std::make_unsigned_t<T>>(b[i]) << (8 * i)));
    return static_cast<T>(u);
  }
  //! Writes an integer object (little endian, sizeof(T) bytes, expedited).
  template <std::integral T>
  void download_value(std::size_t iface, std::uint8_t node, std::uint16_t index, std::uint8_t sub,
                      T value, std::int64_t timeout_ns = kSdoDefaultTimeoutNs) {
    std::array<std::uint8_t, sizeof(T)> b{};
    const auto u = static_cast<std::make_unsigned_t<T>>(value);
    for (std::size_t i = 0; i < sizeof(T); ++i) b[i] = static_cast<std::uint8_t>(u >> (8 * i));
    download(iface, node, index, sub, b, timeout_ns);
  }

  //! Sends one frame, retrying while the TX queue is full for up to timeout_ns [ns].
  //! @throws std::runtime_error naming the interface and the bus status.
  void send(std::size_t iface, const CanFrame& f, std::int64_t timeout_ns = 100'000'000);
  //! Sends an NMT command (node 0 = all). @throws std::runtime_error as send().
  void send_nmt(std::size_t iface, NmtCommand command, std::uint8_t node);
  //! Lets time pass until a received frame satisfies match (returned) or timeout_ns [ns] passes
  //! (std::nullopt). Frames before the match still reach the observer and the EMCY log.
  std::optional<RxFrame> wait_for(const std::function<bool(const RxFrame&)>& match,
                                  std::int64_t timeout_ns);
  //! Lets duration_ns [ns] pass, receiving and dispatching frames.
  void wait(std::int64_t duration_ns);

  //! The last EMCY node sent on iface since the runner started (error resets included).
  [[nodiscard]] std::optional<Emcy> last_emcy(std::size_t iface, std::uint8_t node) const;
  //! Every EMCY received, oldest first (iface, emcy).
  [[nodiscard]] const std::vector<std::pair<std::size_t, Emcy>>& emcy_log() const noexcept {
    return emcy_log_;
  }
  //! Frames received so far.
  [[nodiscard]] std::uint64_t frames_received() const noexcept { return received_; }

  [[nodiscard]] CanBus& bus() noexcept { return *bus_; }
  [[nodiscard]] const BusClock& clock() const noexcept { return clock_; }
  [[nodiscard]] std::int64_t now_ns() const { return clock_.now(); }
  //! "node 3", or "node 3 on can1" when the bus has several interfaces.
  [[nodiscard]] std::string node_name(std::size_t iface, std::uint8_t node) const;

 private:
  SdoClient& client(std::size_t iface, std::uint8_t node);
  //! Runs the transfer to its end; its status (no throw).
  SdoStatus run(SdoClient& c);
  //! Throws SdoTransferError unless c is done.
  void finish(const SdoClient& c, int attempts) const;
  //! Receives everything waiting; returns the first frame that satisfies match (if any).
  std::optional<RxFrame> pump(const std::function<bool(const RxFrame&)>* match);
  void check_size(std::size_t iface, std::uint8_t node, std::uint16_t index, std::uint8_t sub,
                  std::size_t got, std::size_t want, const char* type) const;
  void idle_wait(std::int64_t until_ns);

  CanBus* bus_;
  BusClock clock_;
  FrameObserver observer_;
  std::vector<std::unique_ptr<SdoClient>> clients_;
  SdoClient* active_ = nullptr;
  std::vector<std::pair<std::size_t, Emcy>> emcy_log_;
  std::uint64_t received_ = 0;
  bool last_size_indicated_ = true;  //!< the last upload's size was indicated by the device
  int retries_ = 0;                  //!< see set_retries
  std::uint64_t retried_ = 0;        //!< see retried
};

}  // namespace ilcan::drivers::canopen
