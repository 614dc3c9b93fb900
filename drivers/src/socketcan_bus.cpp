#include "ilcan/drivers/socketcan_bus.hpp"

#include <linux/can.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <ctime>
#include <stdexcept>

// The CMSG_* macros of <sys/socket.h> are C and use C-style casts.
#pragma GCC diagnostic ignored "-Wold-style-cast"
#pragma GCC diagnostic ignored "-Wsign-conversion"
#pragma GCC diagnostic ignored "-Wcast-align"

namespace ilcan::drivers {
namespace {

[[noreturn]] void fail(const std::string& iface, const char* call, int err) {
  throw std::runtime_error("SocketCAN " + iface + ": " + call + " failed: " +
                           std::strerror(err));
}

// Kernel frame <-> CanFrame. canfd_frame is a superset of can_frame (same first 8 bytes).
void to_kernel(const CanFrame& f, canfd_frame& k) noexcept {
  std::memset(&k, 0, sizeof k);
  if (f.error()) {
    k.can_id = (f.id & CAN_ERR_MASK) | CAN_ERR_FLAG;
  } else if (f.extended()) {
    k.can_id = (f.id & CAN_EFF_MASK) | CAN_EFF_FLAG;
  } else {
    k.can_id = f.id & CAN_SFF_MASK;
  }
  if (f.remote()) k.can_id |= CAN_RTR_FLAG;
  k.len = f.len;
  if (f.fd()) {
    k.flags = f.fd_flags;
  } else {
    // struct can_frame keeps the raw DLC in its 4th byte (len8_dlc); that is __res1 here.
    k.__res1 = f.len8_dlc;
  }
  std::memcpy(k.data, f.data.data(), f.len);
}

void from_kernel(const canfd_frame& k, bool fd, CanFrame& f) noexcept {
  f = CanFrame{};
  if ((k.can_id & CAN_ERR_FLAG) != 0) {
    f.flags |= kError;
    f.id = k.can_id & CAN_ERR_MASK;
  } else if ((k.can_id & CAN_EFF_FLAG) != 0) {
    f.flags |= kExtended;
    f.id = k.can_id & CAN_EFF_MASK;
  } else {
    f.id = k.can_id & CAN_SFF_MASK;
  }
  if ((k.can_id & CAN_RTR_FLAG) != 0) f.flags |= kRemote;
  const std::size_t max = fd ? kFdMaxLen : kClassicMaxLen;
  f.len = static_cast<std::uint8_t>(k.len > max ? max : k.len);
  if (fd) {
    f.flags |= kFd;
    f.fd_flags = k.flags & 0x0F;
  } else if (f.len == 8 && k.__res1 > 8 && k.__res1 <= 15) {
    f.len8_dlc = k.__res1;
  }
  if (!f.remote()) std::memcpy(f.data.data(), k.data, f.len);
}

BusStatus status_of(int err) noexcept {
  switch (err) {
    case EAGAIN: return BusStatus::kWouldBlock;
    case ENOBUFS: return BusStatus::kNoBuffers;
    case ENETDOWN:
    case ENODEV:
    case ENXIO: return BusStatus::kDown;
    case EINVAL:
    case EMSGSIZE: return BusStatus::kInvalid;
    default: return BusStatus::kError;
  }
}

constexpr std::size_t kCmsgSpace =
    CMSG_SPACE(sizeof(struct timespec)) + CMSG_SPACE(sizeof(std::uint32_t)) + 64;

}  // namespace

// Everything one interface needs, allocated once when the bus is opened.
struct SocketCanBus::Port {
  std::string name;
  int fd = -1;
  bool fd_frames = false;
  BusCounters counters;
  std::array<canfd_frame, kBatch> rx_frames{};
  std::array<iovec, kBatch> rx_iov{};
  std::array<mmsghdr, kBatch> rx_msgs{};
  std::array<std::array<char, kCmsgSpace>, kBatch> rx_cmsg{};
  std::array<canfd_frame, kBatch> tx_frames{};
  std::array<iovec, kBatch> tx_iov{};
  std::array<mmsghdr, kBatch> tx_msgs{};
};

SocketCanBus::SocketCanBus(const SocketCanOptions& options) {
  if (options.interfaces.empty()) throw std::runtime_error("SocketCAN: no interface given");
  if (options.interfaces.size() > 255)
    throw std::runtime_error("SocketCAN: at most 255 interfaces, got " +
                             std::to_string(options.interfaces.size()));
  for (const std::string& name : options.interfaces) {
    auto p = std::make_unique<Port>();
    p->name = name;
    if (name.empty() || name.size() >= IFNAMSIZ)
      throw std::runtime_error("SocketCAN: interface name '" + name + "' must have 1.." +
                               std::to_string(IFNAMSIZ - 1) + " characters");
    p->fd = ::socket(PF_CAN, SOCK_RAW | SOCK_NONBLOCK | SOCK_CLOEXEC, CAN_RAW);
    if (p->fd < 0) fail(name, "socket(PF_CAN, SOCK_RAW, CAN_RAW)", errno);
    ports_.push_back(std::move(p));
    Port& port = *ports_.back();

    ifreq ifr{};
    std::strncpy(ifr.ifr_name, name.c_str(), IFNAMSIZ - 1);
    if (::ioctl(port.fd, SIOCGIFINDEX, &ifr) < 0) fail(name, "ioctl(SIOCGIFINDEX)", errno);
    const int ifindex = ifr.ifr_ifindex;
    if (::ioctl(port.fd, SIOCGIFMTU, &ifr) < 0) fail(name, "ioctl(SIOCGIFMTU)", errno);
    const int on = 1;
    if (options.enable_fd && ifr.ifr_mtu == static_cast<int>(CANFD_MTU)) {
      if (::setsockopt(port.fd, SOL_CAN_RAW, CAN_RAW_FD_FRAMES, &on, sizeof on) < 0)
        fail(name, "setsockopt(CAN_RAW_FD_FRAMES)", errno);
      port.fd_frames = true;
    }
    if (!options.filters.empty()) {
      std::vector<can_filter> k;
      k.reserve(options.filters.size());
      for (const IdFilter& f : options.filters) {
        can_filter cf{};
        if (f.any_format) {
          cf.can_id = f.id & CAN_EFF_MASK;
          cf.can_mask = f.mask & CAN_EFF_MASK;
        } else if (f.extended) {
          cf.can_id = (f.id & CAN_EFF_MASK) | CAN_EFF_FLAG;
          cf.can_mask = (f.mask & CAN_EFF_MASK) | CAN_EFF_FLAG | CAN_RTR_FLAG;
        } else {
          cf.can_id = f.id & CAN_SFF_MASK;
          cf.can_mask = (f.mask & CAN_SFF_MASK) | CAN_EFF_FLAG | CAN_RTR_FLAG;
        }
        k.push_back(cf);
      }
      if (::setsockopt(port.fd, SOL_CAN_RAW, CAN_RAW_FILTER, k.data(),
                       static_cast<socklen_t>(k.size() * sizeof(can_filter))) < 0)
        fail(name, "setsockopt(CAN_RAW_FILTER)", errno);
    }
    const can_err_mask_t err_mask = options.error_mask & CAN_ERR_MASK;
    if (::setsockopt(port.fd, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &err_mask, sizeof err_mask) < 0)
      fail(name, "setsockopt(CAN_RAW_ERR_FILTER)", errno);
    if (options.receive_own &&
        ::setsockopt(port.fd, SOL_CAN_RAW, CAN_RAW_RECV_OWN_MSGS, &on, sizeof on) < 0)
      fail(name, "setsockopt(CAN_RAW_RECV_OWN_MSGS)", errno);
    if (::setsockopt(port.fd, SOL_SOCKET, SO_TIMESTAMPNS, &on, sizeof on) < 0)
      fail(name, "setsockopt(SO_TIMESTAMPNS)", errno);
    if (::setsockopt(port.fd, SOL_SOCKET, SO_RXQ_OVFL, &on, sizeof on) < 0)
      fail(name, "setsockopt(SO_RXQ_OVFL)", errno);
    if (options.rcvbuf_bytes > 0 &&
        ::setsockopt(port.fd, SOL_SOCKET, SO_RCVBUF, &options.rcvbuf_bytes,
                     sizeof options.rcvbuf_bytes) < 0)
      fail(name, "setsockopt(SO_RCVBUF)", errno);

    sockaddr_can addr{};
    addr.can_family = AF_CAN;
    addr.can_ifindex = ifindex;
    if (::bind(port.fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) < 0)
      fail(name, "bind", errno);

    for (std::size_t i = 0; i < kBatch; ++i) {
      port.rx_iov[i] = {&port.rx_frames[i], sizeof(canfd_frame)};
      port.tx_iov[i] = {&port.tx_frames[i], sizeof(canfd_frame)};
    }
  }
}

SocketCanBus::~SocketCanBus() {
  for (auto& p : ports_)
    if (p->fd >= 0) ::close(p->fd);
}

std::size_t SocketCanBus::interface_count() const noexcept { return ports_.size(); }

std::string_view SocketCanBus::interface_name(std::size_t i) const noexcept {
  return i < ports_.size() ? std::string_view(ports_[i]->name) : std::string_view();
}

bool SocketCanBus::fd_capable(std::size_t i) const noexcept {
  return i < ports_.size() && ports_[i]->fd_frames;
}

int SocketCanBus::fd(std::size_t i) const noexcept { return i < ports_.size() ? ports_[i]->fd : -1; }

const BusCounters& SocketCanBus::counters(std::size_t i) const noexcept {
  static const BusCounters kNone{};
  return i < ports_.size() ? ports_[i]->counters : kNone;
}

// Up to kBatch frames go to the kernel in one sendmmsg(2). The kernel stops at the first frame
// it refuses and returns how many it took, dropping that frame's errno; the loop then starts a
// new call at the refused frame, which either goes through (the queue drained meanwhile) or
// fails at once with the reason. So `sent` counts the accepted prefix and `status` is the first
// refusal's own, as the CanBus contract says, at the cost of one more call only on a refusal.
SendResult SocketCanBus::send(std::size_t iface, std::span<const CanFrame> frames) noexcept {
  SendResult r;
  if (iface >= ports_.size()) {
    r.status = BusStatus::kInvalid;
    return r;
  }
  Port& p = *ports_[iface];
  while (r.sent < frames.size()) {
    const std::size_t n = std::min(kBatch, frames.size() - r.sent);
    std::size_t built = 0;
    for (; built < n; ++built) {
      const CanFrame& f = frames[r.sent + built];
      // Refused below once the frames before it are sent: an FD frame on a classic link, or a
      // length no frame has (it would overrun the kernel frame's payload).
      if ((f.fd() && !p.fd_frames) || f.len > kFdMaxLen) break;
      to_kernel(f, p.tx_frames[built]);
      p.tx_iov[built].iov_len = f.fd() ? CANFD_MTU : CAN_MTU;
      p.tx_msgs[built] = mmsghdr{};
      p.tx_msgs[built].msg_hdr.msg_iov = &p.tx_iov[built];
      p.tx_msgs[built].msg_hdr.msg_iovlen = 1;
    }
    if (built == 0) {
      r.status = BusStatus::kInvalid;  // a frame this link cannot carry
      return r;
    }
    const int sent = ::sendmmsg(p.fd, p.tx_msgs.data(), static_cast<unsigned>(built), MSG_DONTWAIT);
    if (sent < 0) {
      const int err = errno;
      r.status = status_of(err);
      if (err == ENOBUFS) {
        ++p.counters.tx_enobufs;
      } else if (err == EAGAIN) {
        ++p.counters.tx_eagain;
      } else {
        ++p.counters.os_errors;
        p.counters.last_errno = err;
      }
      return r;
    }
    if (sent == 0) {  // not for a non-empty batch; never spin on it
      r.status = BusStatus::kWouldBlock;
      return r;
    }
    r.sent += static_cast<std::size_t>(sent);
    p.counters.tx_frames += static_cast<std::uint64_t>(sent);
    // sent < built: the kernel refused frame r.sent; the next pass asks again and learns why.
  }
  return r;
}

std::size_t SocketCanBus::receive(std::span<RxFrame> out) noexcept {
  std::size_t got = 0;
  const std::size_t nports = ports_.size();
  for (std::size_t k = 0; k < nports && got < out.size(); ++k) {
    const std::size_t idx = (next_rx_ + k) % nports;
    Port& p = *ports_[idx];
    while (got < out.size()) {
      const std::size_t want = std::min(kBatch, out.size() - got);
      for (std::size_t i = 0; i < want; ++i) {
        p.rx_msgs[i] = mmsghdr{};
        p.rx_msgs[i].msg_hdr.msg_iov = &p.rx_iov[i];
        p.rx_msgs[i].msg_hdr.msg_iovlen = 1;
        p.rx_msgs[i].msg_hdr.msg_control = p.rx_cmsg[i].data();
        p.rx_msgs[i].msg_hdr.msg_controllen = kCmsgSpace;
      }
      const int n = ::recvmmsg(p.fd, p.rx_msgs.data(), static_cast<unsigned>(want), MSG_DONTWAIT,
                               nullptr);
      if (n <= 0) {
        if (n < 0 && errno != EAGAIN) {
          ++p.counters.os_errors;
          p.counters.last_errno = errno;
        }
        break;
      }
      for (int i = 0; i < n; ++i) {
        const mmsghdr& m = p.rx_msgs[static_cast<std::size_t>(i)];
        const bool fd = m.msg_len == CANFD_MTU;
        if (m.msg_len != CANFD_MTU && m.msg_len != CAN_MTU) {
          ++p.counters.os_errors;  // not a CAN frame size: ignore it (can-utils does too)
          continue;
        }
        RxFrame& r = out[got++];
        from_kernel(p.rx_frames[static_cast<std::size_t>(i)], fd, r.frame);
        r.iface = static_cast<std::uint8_t>(idx);
        r.tx_echo = (m.msg_hdr.msg_flags & MSG_CONFIRM) != 0;
        r.t_ns = 0;
        msghdr hdr = m.msg_hdr;
        for (cmsghdr* c = CMSG_FIRSTHDR(&hdr); c != nullptr; c = CMSG_NXTHDR(&hdr, c)) {
          if (c->cmsg_level != SOL_SOCKET) continue;
          if (c->cmsg_type == SO_TIMESTAMPNS) {
            timespec ts{};
            std::memcpy(&ts, CMSG_DATA(c), sizeof ts);
            r.t_ns = static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
          } else if (c->cmsg_type == SO_RXQ_OVFL) {
            std::uint32_t drops = 0;
            std::memcpy(&drops, CMSG_DATA(c), sizeof drops);
            p.counters.rx_dropped = drops;  // the kernel counts cumulatively per socket
          }
        }
        if (r.t_ns == 0) {
          timespec ts{};
          ::clock_gettime(CLOCK_REALTIME, &ts);
          r.t_ns = static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
        }
        ++p.counters.rx_frames;
        if (r.frame.error()) ++p.counters.rx_error_frames;
      }
      if (static_cast<std::size_t>(n) < want) break;
    }
  }
  next_rx_ = nports == 0 ? 0 : (next_rx_ + 1) % nports;
  return got;
}

bool SocketCanBus::wait_readable(int timeout_ms) const noexcept {
  std::array<pollfd, 16> fds{};
  const std::size_t n = std::min(fds.size(), ports_.size());
  for (std::size_t i = 0; i < n; ++i) fds[i] = {ports_[i]->fd, POLLIN, 0};
  return ::poll(fds.data(), n, timeout_ms) > 0;
}

bool socketcan_available() noexcept {
  const int fd = ::socket(PF_CAN, SOCK_RAW | SOCK_CLOEXEC, CAN_RAW);
  if (fd < 0) return false;
  ::close(fd);
  return true;
}

}  // namespace ilcan::drivers
