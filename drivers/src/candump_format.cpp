// candump log writer: candump's line format (candump.c `"(%010lu.%06lu) %*s %s%s\n"`, lib.c
// sprint_canframe / snprintf_canframe) written by hand into a caller's buffer, so one line
// costs no allocation, no locale and no printf parsing: usable on the real-time trace path.
#include <algorithm>
#include <array>
#include <cerrno>
#include <cstring>
#include <limits>
#include <string>

#include "candump_detail.hpp"
#include "ilcan/drivers/candump_log.hpp"

namespace ilcan::drivers {
namespace {

constexpr char kHexDigits[] = "0123456789ABCDEF";

constexpr std::array<char, 512> make_hex_pairs() noexcept {
  std::array<char, 512> t{};
  for (std::size_t b = 0; b < 256; ++b) {
    t[2 * b] = kHexDigits[b >> 4U];
    t[2 * b + 1] = kHexDigits[b & 0xFU];
  }
  return t;
}
constexpr std::array<char, 512> kHexPairs = make_hex_pairs();

constexpr std::array<char, 200> make_dec_pairs() noexcept {
  std::array<char, 200> t{};
  for (std::size_t v = 0; v < 100; ++v) {
    t[2 * v] = static_cast<char>('0' + v / 10);
    t[2 * v + 1] = static_cast<char>('0' + v % 10);
  }
  return t;
}
constexpr std::array<char, 200> kDecPairs = make_dec_pairs();

inline char* put(char* o, std::string_view s) noexcept {
  std::memcpy(o, s.data(), s.size());
  return o + s.size();
}

inline char* put_hex_byte(char* o, std::uint8_t b) noexcept {
  std::memcpy(o, &kHexPairs[std::size_t{2} * b], 2);
  return o + 2;
}

// `digits` upper-case hex digits of v (3 or 8).
inline char* put_hex_id(char* o, std::uint32_t v, int digits) noexcept {
  for (int i = digits - 1; i >= 0; --i) {
    o[i] = kHexDigits[v & 0xFU];
    v >>= 4U;
  }
  return o + digits;
}

// v in decimal, zero-padded to at least `width` digits (printf "%0*llu"); width <= 20.
inline char* put_dec(char* o, std::uint64_t v, std::size_t width) noexcept {
  std::array<char, 20> tmp{};
  std::size_t n = 0;
  while (v >= 100) {
    const auto r = static_cast<std::size_t>(v % 100);
    v /= 100;
    tmp[n++] = kDecPairs[2 * r + 1];
    tmp[n++] = kDecPairs[2 * r];
  }
  if (v >= 10) {
    tmp[n++] = kDecPairs[2 * v + 1];
    tmp[n++] = kDecPairs[2 * v];
  } else {
    tmp[n++] = static_cast<char>('0' + v);
  }
  while (n < width) tmp[n++] = '0';
  for (std::size_t i = 0; i < n; ++i) o[i] = tmp[n - 1 - i];
  return o + n;
}

// Exactly `digits` decimal digits of v (v < 10^digits).
inline char* put_fixed(char* o, std::uint32_t v, int digits) noexcept {
  for (int i = digits - 1; i >= 0; --i) {
    o[i] = static_cast<char>('0' + v % 10);
    v /= 10;
  }
  return o + digits;
}

}  // namespace

std::int64_t LogEntry::t_ns() const noexcept {
  constexpr std::uint64_t kMaxSec =
      static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max()) / 1'000'000'000U;
  std::int64_t t = 0;
  if (sec > kMaxSec ||
      __builtin_mul_overflow(static_cast<std::int64_t>(sec), std::int64_t{1'000'000'000}, &t) ||
      __builtin_add_overflow(t, static_cast<std::int64_t>(nsec), &t))
    return std::numeric_limits<std::int64_t>::max();
  return t;
}

void LogEntry::set_t_ns(std::int64_t t) noexcept {
  if (t < 0) t = 0;
  sec = static_cast<std::uint64_t>(t / 1'000'000'000);
  nsec = static_cast<std::uint32_t>(t % 1'000'000'000);
}

LogEntry LogEntry::frame_entry(const CanFrame& f, std::int64_t t, std::uint16_t iface_index,
                               LogDirection direction, std::uint8_t fraction_digits) noexcept {
  LogEntry e;
  e.frame = f;
  e.set_t_ns(t);
  e.iface = iface_index;
  e.dir = direction;
  e.frac_digits = fraction_digits == 9 ? 9 : 6;
  return e;
}

LogEntry LogEntry::drop_entry(std::uint32_t dropped_frames, std::uint32_t total,
                              std::uint16_t iface_index) noexcept {
  LogEntry e;
  e.kind = Kind::kDropCount;
  e.dropped = dropped_frames;
  e.total_drops = total;
  e.iface = iface_index;
  return e;
}

std::size_t format_frame(const CanFrame& f, char* out) noexcept {
  char* o = out;
  if (f.error()) {
    o = put_hex_id(o, (f.id & kExtendedIdMask) | 0x20000000U, 8);
  } else if (f.extended()) {
    o = put_hex_id(o, f.id & kExtendedIdMask, 8);
  } else {
    o = put_hex_id(o, f.id & kStandardIdMask, 3);
  }
  *o++ = '#';
  // Error frames are classic data frames (the kernel never sends them remote or FD).
  const bool fd = f.fd() && !f.error();
  if (!fd && f.remote() && !f.error()) {
    *o++ = 'R';
    const std::uint8_t len = std::min<std::uint8_t>(f.len, kClassicMaxLen);
    if (len != 0) {
      *o++ = static_cast<char>('0' + len);
      if (len == kClassicMaxLen && f.len8_dlc > kClassicMaxLen && f.len8_dlc <= 15) {
        *o++ = '_';
        *o++ = kHexDigits[f.len8_dlc];
      }
    }
    return static_cast<std::size_t>(o - out);
  }
  if (fd) {
    *o++ = '#';
    *o++ = kHexDigits[f.fd_flags & 0xFU];
  }
  const std::size_t len = std::min<std::size_t>(f.len, fd ? kFdMaxLen : kClassicMaxLen);
  for (std::size_t i = 0; i < len; ++i) o = put_hex_byte(o, f.data[i]);
  if (!fd && len == kClassicMaxLen && f.len8_dlc > kClassicMaxLen && f.len8_dlc <= 15) {
    *o++ = '_';
    *o++ = kHexDigits[f.len8_dlc];
  }
  return static_cast<std::size_t>(o - out);
}

std::size_t format_entry(const LogEntry& e, std::string_view iface_name, std::size_t iface_width,
                         char* out) noexcept {
  if (iface_name.size() > kMaxIfaceName) return 0;
  char* o = out;
  if (e.kind == LogEntry::Kind::kDropCount) {
    // candump: "DROPCOUNT: dropped %u CAN frame%s on '%s' socket (total drops %u)\n"
    o = put(o, "DROPCOUNT: dropped ");
    o = put_dec(o, e.dropped, 1);
    o = put(o, e.dropped > 1 ? std::string_view(" CAN frames on '") : " CAN frame on '");
    o = put(o, iface_name);
    o = put(o, "' socket (total drops ");
    o = put_dec(o, e.total_drops, 1);
    o = put(o, ")\n");
    return static_cast<std::size_t>(o - out);
  }
  if (iface_width > kMaxIfaceName) return 0;
  *o++ = '(';
  o = put_dec(o, e.sec, std::clamp<std::size_t>(e.sec_digits, 1, 20));
  *o++ = '.';
  const std::uint32_t nsec = std::min<std::uint32_t>(e.nsec, 999'999'999U);
  o = e.frac_digits == 9 ? put_fixed(o, nsec, 9) : put_fixed(o, nsec / 1000U, 6);
  *o++ = ')';
  *o++ = ' ';
  if (iface_width > iface_name.size()) {
    const std::size_t pad = iface_width - iface_name.size();
    std::memset(o, ' ', pad);
    o += pad;
  }
  o = put(o, iface_name);
  *o++ = ' ';
  o += format_frame(e.frame, o);
  if (e.dir != LogDirection::kNone) {
    *o++ = ' ';
    *o++ = e.dir == LogDirection::kTx ? 'T' : 'R';
  }
  *o++ = '\n';
  return static_cast<std::size_t>(o - out);
}

std::string format_candump(const CandumpLog& log) {
  // Lines go through a small buffer into reserved capacity: no zero-filling of the result,
  // and few page faults on it.
  std::string out;
  out.reserve(log.entries.size() * 56 + 64);
  detail::advise_huge_pages(out.data(), out.capacity());
  std::array<char, 16384> chunk;  // NOLINT(cppcoreguidelines-pro-type-member-init): written first
  std::size_t used = 0;
  for (std::size_t i = 0; i < log.entries.size(); ++i) {
    const LogEntry& e = log.entries[i];
    if (e.iface >= log.interfaces.size()) {
      throw std::out_of_range("format_candump: entry " + std::to_string(i) +
                              " refers to interface " + std::to_string(e.iface) +
                              ", expected an index below " + std::to_string(log.interfaces.size()));
    }
    if (chunk.size() - used < kMaxLogLine) {
      out.append(chunk.data(), used);
      used = 0;
    }
    const std::size_t width = e.name_width != 0 ? e.name_width : log.iface_width;
    const std::size_t n = format_entry(e, log.interfaces[e.iface], width, chunk.data() + used);
    if (n == 0) {
      throw std::invalid_argument("format_candump: entry " + std::to_string(i) +
                                  ": expected an interface name and width of at most " +
                                  std::to_string(kMaxIfaceName) + " characters, found '" +
                                  log.interfaces[e.iface] + "' padded to " + std::to_string(width));
    }
    used += n;
  }
  out.append(chunk.data(), used);
  return out;
}

CandumpWriter::CandumpWriter(const std::string& path, std::size_t iface_width)
    : path_(path), iface_width_(iface_width), buffer_(new char[1U << 20U]) {
  file_ = std::fopen(path.c_str(), "we");
  if (file_ == nullptr) {
    throw std::runtime_error("candump: cannot open '" + path +
                             "' for writing: " + detail::errno_text(errno));
  }
  std::setvbuf(file_, buffer_.get(), _IOFBF, 1U << 20U);
}

CandumpWriter::~CandumpWriter() {
  try {
    close();
  } catch (...) {  // NOLINT(bugprone-empty-catch): a destructor cannot report; close() can
  }
}

void CandumpWriter::write(const LogEntry& e, std::string_view iface_name) {
  if (file_ == nullptr) throw std::runtime_error("candump: write to '" + path_ + "' after close");
  std::array<char, kMaxLogLine> line{};
  const std::size_t width = e.name_width != 0 ? e.name_width : iface_width_;
  const std::size_t n = format_entry(e, iface_name, width, line.data());
  if (n == 0) {
    throw std::invalid_argument("candump: expected an interface name and width of at most " +
                                std::to_string(kMaxIfaceName) + " characters, found '" +
                                std::string(iface_name) + "' padded to " + std::to_string(width));
  }
  if (std::fwrite(line.data(), 1, n, file_) != n)
    throw std::runtime_error("candump: cannot write '" + path_ + "': " + detail::errno_text(errno));
}

void CandumpWriter::close() {
  if (file_ == nullptr) return;
  std::FILE* f = file_;
  file_ = nullptr;
  const bool flushed = std::fflush(f) == 0;
  const int err = errno;
  const bool closed = std::fclose(f) == 0;
  if (!flushed || !closed) {
    throw std::runtime_error("candump: cannot write '" + path_ +
                             "': " + detail::errno_text(flushed ? errno : err));
  }
}

}  // namespace ilcan::drivers
