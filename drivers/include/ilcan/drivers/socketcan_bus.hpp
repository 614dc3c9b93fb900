// SocketCAN implementation of CanBus: one raw socket per interface, CAN FD when the link's
// MTU allows, id filters, error-frame mask, kernel receive timestamps, SO_RXQ_OVFL drop
// counts, batched sendmmsg/recvmmsg. Linux only.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "ilcan/drivers/can_bus.hpp"

namespace ilcan::drivers {

//! A receive filter: a frame passes when (frame.id & mask) == (id & mask) and, unless
//! any_format, its format (11/29-bit) matches `extended`.
struct IdFilter {
  std::uint32_t id = 0;     //!< identifier to match
  std::uint32_t mask = 0;   //!< bits that must match (0 = everything)
  bool extended = false;    //!< match 29-bit frames (else 11-bit)
  bool any_format = false;  //!< match both formats
};

//! How to open the interfaces.
struct SocketCanOptions {
  std::vector<std::string> interfaces;  //!< e.g. {"can0", "can1"}; index = CanBus iface index
  std::vector<IdFilter> filters;        //!< empty = receive every id; else only these ids
  std::uint32_t error_mask = 0x1FFFFFFFU;  //!< error classes to receive (0 = none)
  bool enable_fd = true;                //!< use CAN FD where the link MTU is 72
  bool receive_own = false;             //!< echo our own frames back (RxFrame::tx_echo)
  int rcvbuf_bytes = 0;                 //!< SO_RCVBUF request (0 = kernel default)
};

//! Raw SocketCAN bus over one or more interfaces.
class SocketCanBus final : public CanBus {
 public:
  //! Opens and binds a socket per interface (configure time: may allocate).
  //! @throws std::runtime_error naming the interface, the call and the errno text.
  explicit SocketCanBus(const SocketCanOptions& options);
  ~SocketCanBus() override;

  [[nodiscard]] std::size_t interface_count() const noexcept override;
  [[nodiscard]] std::string_view interface_name(std::size_t i) const noexcept override;
  [[nodiscard]] bool fd_capable(std::size_t i) const noexcept override;
  SendResult send(std::size_t iface, std::span<const CanFrame> frames) noexcept override;
  std::size_t receive(std::span<RxFrame> out) noexcept override;
  [[nodiscard]] const BusCounters& counters(std::size_t i) const noexcept override;

  //! File descriptor of interface i (for poll/epoll by the caller), -1 for a bad index.
  [[nodiscard]] int fd(std::size_t i) const noexcept;
  //! Waits up to timeout_ms for any interface to become readable (not for the RT loop).
  //! Returns true when something is readable.
  bool wait_readable(int timeout_ms) const noexcept;

  //! Frames moved per recvmmsg/sendmmsg call.
  static constexpr std::size_t kBatch = 32;

 private:
  struct Port;
  std::vector<std::unique_ptr<Port>> ports_;
  std::size_t next_rx_ = 0;  //!< round-robin start for fairness between interfaces
};

//! True when this kernel offers SocketCAN (socket(PF_CAN, SOCK_RAW, CAN_RAW) works).
[[nodiscard]] bool socketcan_available() noexcept;

}  // namespace ilcan::drivers
