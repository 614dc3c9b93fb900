// CAN frame types shared by every bus, codec and log: classic CAN (11/29-bit, remote,
// raw DLC 9..15), CAN FD (<= 64 bytes, BRS, ESI) and error frames.
#pragma once

#include <algorithm>
#include <array>
#include <cstddef>
#include <cstdint>

namespace ilcan::drivers {

//! Frame flags (bit set in CanFrame::flags).
enum FrameFlag : std::uint8_t {
  kExtended = 0x01,  //!< 29-bit identifier
  kRemote = 0x02,    //!< remote transmission request (classic only)
  kError = 0x04,     //!< error frame: id holds the error class bits (see error_frame.hpp)
  kFd = 0x08,        //!< CAN FD frame
};

//! CAN FD flags as the kernel and candump carry them (the nibble after `##`).
enum FdFlag : std::uint8_t {
  kBrs = 0x01,  //!< bit rate switch
  kEsi = 0x02,  //!< error state indicator
  kFdf = 0x04,  //!< FD frame marker (newer kernels and can-utils set it on FD frames)
};

inline constexpr std::uint32_t kStandardIdMask = 0x7FFU;      //!< 11-bit id mask
inline constexpr std::uint32_t kExtendedIdMask = 0x1FFFFFFFU;  //!< 29-bit id mask
inline constexpr std::size_t kClassicMaxLen = 8;               //!< classic payload [bytes]
inline constexpr std::size_t kFdMaxLen = 64;                   //!< CAN FD payload [bytes]

//! One CAN frame. Plain data, fixed size, no allocation: safe on the real-time path.
struct CanFrame {
  std::uint32_t id = 0;       //!< identifier without flag bits (error frames: class bits)
  std::uint8_t len = 0;       //!< payload length [bytes]: 0..8 classic, 0..64 FD
  std::uint8_t flags = 0;     //!< FrameFlag bits
  std::uint8_t fd_flags = 0;  //!< FdFlag nibble, kept exactly as received or read
  std::uint8_t len8_dlc = 0;  //!< classic raw DLC 9..15 when len == 8, else 0
  std::array<std::uint8_t, kFdMaxLen> data{};  //!< payload; bytes past len are zero

  [[nodiscard]] constexpr bool extended() const noexcept { return (flags & kExtended) != 0; }
  [[nodiscard]] constexpr bool remote() const noexcept { return (flags & kRemote) != 0; }
  [[nodiscard]] constexpr bool error() const noexcept { return (flags & kError) != 0; }
  [[nodiscard]] constexpr bool fd() const noexcept { return (flags & kFd) != 0; }

  //! A classic data frame with an 11-bit id (len clamped to 8).
  [[nodiscard]] static constexpr CanFrame classic(std::uint32_t id11, const std::uint8_t* bytes,
                                                  std::size_t n) noexcept {
    CanFrame f;
    f.id = id11 & kStandardIdMask;
    f.len = static_cast<std::uint8_t>(std::min(n, kClassicMaxLen));
    for (std::size_t i = 0; i < f.len; ++i) f.data[i] = bytes[i];
    return f;
  }

  //! Same frame on the wire: flags, id, length, raw DLC and payload up to len.
  friend constexpr bool operator==(const CanFrame& a, const CanFrame& b) noexcept {
    if (a.id != b.id || a.len != b.len || a.flags != b.flags || a.fd_flags != b.fd_flags ||
        a.len8_dlc != b.len8_dlc)
      return false;
    for (std::size_t i = 0; i < a.len && i < kFdMaxLen; ++i)
      if (a.data[i] != b.data[i]) return false;
    return true;
  }
};

//! CAN FD payload length for a DLC code 0..15.
[[nodiscard]] constexpr std::uint8_t fd_dlc_to_len(std::uint8_t dlc) noexcept {
  constexpr std::array<std::uint8_t, 16> k{0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64};
  return k[dlc & 0x0FU];
}

//! Smallest DLC code whose FD length holds len bytes (len <= 64).
[[nodiscard]] constexpr std::uint8_t fd_len_to_dlc(std::size_t len) noexcept {
  std::uint8_t dlc = 0;
  while (dlc < 15 && fd_dlc_to_len(dlc) < len) ++dlc;
  return dlc;
}

//! True when len is a length a CAN FD frame can carry (0..8, 12, 16, 20, 24, 32, 48, 64).
[[nodiscard]] constexpr bool fd_len_valid(std::size_t len) noexcept {
  return len <= kFdMaxLen && fd_dlc_to_len(fd_len_to_dlc(len)) == len;
}

}  // namespace ilcan::drivers
