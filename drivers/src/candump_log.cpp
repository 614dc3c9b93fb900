// candump log reader: one pass over the text (a file is read in 256 KiB chunks into one reused
// buffer), 16 bytes at a time with SSE2 and SWAR digit conversion, no allocation per line.
// The grammar is candump's printf format (can-utils candump.c, lib.c), accepted strictly so
// that re-emitting a log reproduces it byte for byte.
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <condition_variable>
#include <cstring>
#include <deque>
#include <exception>
#include <limits>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include "candump_detail.hpp"
#include "ilcan/drivers/candump_log.hpp"

namespace ilcan::drivers {
namespace {

// The line parser looks at most this many bytes from the start of a line (every field has a
// bounded length: 20 + 9 digits of time, 64 columns of name, 8 + 2 + 128 characters of frame),
// so lines that start at least this far from the end of the text need no bounds checks. The
// last few lines are copied into a zero-padded buffer with a guaranteed final '\n'.
constexpr std::size_t kLookahead = 512;
constexpr std::size_t kNoPending = std::numeric_limits<std::size_t>::max();
const LogEntry kBlank{};  // what every frame entry starts from

constexpr std::array<std::uint8_t, 256> make_hex_table() noexcept {
  std::array<std::uint8_t, 256> t{};
  for (auto& v : t) v = 0xFF;
  for (unsigned c = '0'; c <= '9'; ++c) t[c] = static_cast<std::uint8_t>(c - '0');
  for (unsigned c = 'A'; c <= 'F'; ++c) t[c] = static_cast<std::uint8_t>(c - 'A' + 10);
  return t;
}
constexpr std::array<std::uint8_t, 256> kHex = make_hex_table();

//! Value of an upper-case hex digit, > 15 for anything else.
inline unsigned hex(char c) noexcept { return kHex[static_cast<unsigned char>(c)]; }
//! Value of a decimal digit, > 9 for anything else.
inline unsigned digit(char c) noexcept {
  return static_cast<unsigned>(static_cast<unsigned char>(c)) - unsigned{'0'};
}
//! A byte that may be part of an interface name (no blank, no control character).
inline bool name_char(char c) noexcept {
  const auto u = static_cast<unsigned char>(c);
  return u > 0x20 && u != 0x7F;
}

//! Number of leading ones of a 16-bit lane mask (0..16).
inline unsigned run_length(unsigned mask16) noexcept {
  return static_cast<unsigned>(__builtin_ctz(~mask16));  // ~mask has bit 16 set: never 0
}

// 16 bytes at a time: which of them are digits, hex digits, spaces or name characters, and
// the hex digits' values. SSE2 is baseline on x86-64; other targets take the scalar loops.
#if defined(__SSE2__)
struct Block16 {
  __m128i c;
  explicit Block16(const char* p) noexcept
      : c(_mm_loadu_si128(reinterpret_cast<const __m128i*>(p))) {}
  [[nodiscard]] unsigned digits() const noexcept {
    const __m128i d = _mm_and_si128(_mm_cmpgt_epi8(c, _mm_set1_epi8('0' - 1)),
                                    _mm_cmplt_epi8(c, _mm_set1_epi8('9' + 1)));
    return static_cast<unsigned>(_mm_movemask_epi8(d));
  }
  [[nodiscard]] unsigned spaces() const noexcept {
    return static_cast<unsigned>(_mm_movemask_epi8(_mm_cmpeq_epi8(c, _mm_set1_epi8(' '))));
  }
  [[nodiscard]] unsigned name_chars() const noexcept {  // > 0x20 unsigned, not 0x7F
    const __m128i ge = _mm_cmpeq_epi8(_mm_max_epu8(c, _mm_set1_epi8(0x21)), c);
    const __m128i del = _mm_cmpeq_epi8(c, _mm_set1_epi8(0x7F));
    return static_cast<unsigned>(_mm_movemask_epi8(_mm_andnot_si128(del, ge)));
  }
  //! Mask of upper-case hex digits; bytes_out: the bytes the first 16 characters spell (two
  //! characters each, first one high), garbage where the characters are not hex.
  [[nodiscard]] unsigned hex_digits(std::uint64_t& bytes_out) const noexcept {
    const __m128i d = _mm_and_si128(_mm_cmpgt_epi8(c, _mm_set1_epi8('0' - 1)),
                                    _mm_cmplt_epi8(c, _mm_set1_epi8('9' + 1)));
    const __m128i l = _mm_and_si128(_mm_cmpgt_epi8(c, _mm_set1_epi8('A' - 1)),
                                    _mm_cmplt_epi8(c, _mm_set1_epi8('F' + 1)));
    const __m128i nib =
        _mm_add_epi8(_mm_and_si128(c, _mm_set1_epi8(0x0F)), _mm_and_si128(l, _mm_set1_epi8(9)));
    const __m128i hi = _mm_slli_epi16(_mm_and_si128(nib, _mm_set1_epi16(0x00FF)), 4);
    const __m128i lo = _mm_srli_epi16(nib, 8);
    const __m128i both = _mm_or_si128(hi, lo);  // each 16-bit lane: one byte value 0..255
    bytes_out = static_cast<std::uint64_t>(_mm_cvtsi128_si64(_mm_packus_epi16(both, both)));
    return static_cast<unsigned>(_mm_movemask_epi8(_mm_or_si128(d, l)));
  }
};
#else
struct Block16 {
  const char* p;
  explicit Block16(const char* at) noexcept : p(at) {}
  template <typename F>
  [[nodiscard]] unsigned mask(F f) const noexcept {
    unsigned m = 0;
    for (unsigned i = 0; i < 16; ++i) m |= f(p[i]) ? 1U << i : 0U;
    return m;
  }
  [[nodiscard]] unsigned digits() const noexcept {
    return mask([](char c) { return digit(c) <= 9; });
  }
  [[nodiscard]] unsigned spaces() const noexcept {
    return mask([](char c) { return c == ' '; });
  }
  [[nodiscard]] unsigned name_chars() const noexcept { return mask(name_char); }
  [[nodiscard]] unsigned hex_digits(std::uint64_t& bytes_out) const noexcept {
    std::uint64_t b = 0;
    for (unsigned i = 0; i < 8; ++i)
      b |= std::uint64_t{(hex(p[2 * i]) & 0xFU) << 4U | (hex(p[2 * i + 1]) & 0xFU)} << (8 * i);
    bytes_out = b;
    return mask([](char c) { return hex(c) <= 15; });
  }
};
#endif

//! Value of the 8 decimal digits at p (validated by the caller).
inline std::uint64_t eight_digits(std::uint64_t v) noexcept {
  // Little-endian SWAR: pairs, then quads, then the eight (two multiplications).
  v -= 0x3030303030303030ULL;
  v = v * 10 + (v >> 8U);
  v = (((v & 0x000000FF000000FFULL) * (100 + (1000000ULL << 32U))) +
       (((v >> 16U) & 0x000000FF000000FFULL) * (1 + (10000ULL << 32U)))) >>
      32U;
  return v;
}
inline std::uint64_t load8(const char* p) noexcept {
  std::uint64_t v;
  std::memcpy(&v, p, 8);
  return v;
}

//! Where a line went wrong and what was expected there.
struct Failure {
  const char* at = nullptr;
  const char* expected = nullptr;
};

inline const char* fail(Failure& f, const char* at, const char* expected) noexcept {
  f.at = at;
  f.expected = expected;
  return nullptr;
}

// <frame> at p (see the header's grammar) into f, which must be zero on entry. Returns the
// first byte after the frame, or nullptr with `failure` set. Reads at most ~170 bytes.
[[gnu::always_inline]] inline const char* scan_frame(const char* p, CanFrame& f,
                                                     Failure& failure) noexcept {
  std::uint64_t bytes = 0;
  const unsigned n = run_length(Block16(p).hex_digits(bytes));
  if (n == 3 && p[3] == '#') [[likely]] {
    // bytes: (d0 d1) (d2 '#'): the '#' spells a low nibble, dropped by the shift.
    const auto id = static_cast<std::uint32_t>((bytes & 0xFFU) << 4U | (bytes >> 12U & 0xFU));
    if (id > kStandardIdMask) [[unlikely]]
      return fail(failure, p, "an 11-bit CAN id 000..7FF");
    f.id = id;
  } else if (n == 8 && p[8] == '#') {
    const std::uint32_t id = __builtin_bswap32(static_cast<std::uint32_t>(bytes));
    if ((id & 0xC0000000U) != 0) [[unlikely]]
      return fail(failure, p, "an 8-digit CAN id below 40000000 (29-bit id, or error frame)");
    if ((id & 0x20000000U) != 0) {
      f.id = id & kExtendedIdMask;
      f.flags = kError;
    } else {
      f.id = id;
      f.flags = kExtended;
    }
  } else [[unlikely]] {
    return fail(failure, p, "3 or 8 hex digits of CAN id and '#'");
  }
  p += n + 1;

  if (*p == 'R') {  // remote request: R, R1..R8, R8_9..R8_F
    if (f.error()) [[unlikely]]
      return fail(failure, p, "data after an error frame's id (error frames are never remote)");
    f.flags = static_cast<std::uint8_t>(f.flags | kRemote);
    ++p;
    const unsigned len = digit(*p);
    if (len == 0) [[unlikely]]
      return fail(failure, p, "a remote length 1..8 or nothing (candump writes no 'R0')");
    if (len <= 8) {
      f.len = static_cast<std::uint8_t>(len);
      ++p;
      if (len == 8 && *p == '_') {
        const unsigned dlc = hex(p[1]);
        if (dlc < 9 || dlc > 15) [[unlikely]]
          return fail(failure, p, "a raw DLC 9..F after '_'");
        f.len8_dlc = static_cast<std::uint8_t>(dlc);
        p += 2;
      }
    }
    return p;
  }

  bool fd = false;
  if (*p == '#') {  // CAN FD: ##<flags nibble><data>
    if (f.error()) [[unlikely]]
      return fail(failure, p, "classic data after an error frame's id (no CAN FD error frames)");
    const unsigned flags = hex(p[1]);
    if (flags > 15) [[unlikely]]
      return fail(failure, p + 1, "a hex digit of CAN FD flags after '##'");
    f.flags = static_cast<std::uint8_t>(f.flags | kFd);
    f.fd_flags = static_cast<std::uint8_t>(flags);
    fd = true;
    p += 2;
  }

  // Data, 16 characters (8 bytes) at a time.
  const char* const data = p;
  const std::size_t max_len = fd ? kFdMaxLen : kClassicMaxLen;
  const char* const too_many = fd ? "at most 64 data bytes in a CAN FD frame"
                                  : "at most 8 data bytes in a classic frame (16 hex digits)";
  std::size_t len = 0;
  for (;;) {
    const unsigned r = run_length(Block16(p).hex_digits(bytes));
    if ((r & 1U) != 0) [[unlikely]]
      return fail(failure, data, "an even number of hex digits of data");
    const std::size_t nbytes = r / 2;
    if (len + nbytes > max_len) [[unlikely]] {
      return fail(failure, data, too_many);
    }
    if (nbytes != 0) {
      if (nbytes < 8) bytes &= (std::uint64_t{1} << (8 * nbytes)) - 1;
      std::memcpy(f.data.data() + len, &bytes, 8);  // len <= 56 here; zeros past nbytes
    }
    len += nbytes;
    p += r;
    if (r < 16) break;
    if (len == max_len) {  // full (8 classic bytes, the usual case): one more digit is too many
      if (hex(*p) <= 15) [[unlikely]] {
        return fail(failure, data, too_many);
      }
      break;
    }
  }
  f.len = static_cast<std::uint8_t>(len);
  if (fd) {
    if (!fd_len_valid(len)) [[unlikely]]
      return fail(failure, data, "a CAN FD length (0..8, 12, 16, 20, 24, 32, 48 or 64 bytes)");
  } else if (*p == '_') {
    if (len != kClassicMaxLen) [[unlikely]]
      return fail(failure, p, "'_<raw DLC>' only after 8 data bytes");
    const unsigned dlc = hex(p[1]);
    if (dlc < 9 || dlc > 15) [[unlikely]]
      return fail(failure, p, "a raw DLC 9..F after '_'");
    f.len8_dlc = static_cast<std::uint8_t>(dlc);
    p += 2;
  }
  return p;
}

// A decimal count as printf("%u") writes it: 1..10 digits, no leading zero (but "0"),
// <= 2^32 - 1.
const char* scan_count(const char* p, std::uint32_t& v) noexcept {
  if (digit(p[0]) > 9 || (p[0] == '0' && digit(p[1]) <= 9)) return nullptr;
  std::uint64_t acc = 0;
  unsigned n = 0;
  for (; n < 11 && digit(p[n]) <= 9; ++n) acc = acc * 10 + digit(p[n]);
  if (n > 10 || acc > std::numeric_limits<std::uint32_t>::max()) return nullptr;
  v = static_cast<std::uint32_t>(acc);
  return p + n;
}

// Text after a failure, for the message: up to 24 bytes, control bytes escaped.
std::string excerpt(const char* at) {
  if (*at == '\n') return "end of line";
  std::string s = "'";
  std::size_t i = 0;
  for (; i < 24 && at[i] != '\n'; ++i) {
    const auto c = static_cast<unsigned char>(at[i]);
    if (c == '\r') {
      s += "\\r";
    } else if (c == '\t') {
      s += "\\t";
    } else if (c < 0x20 || c >= 0x7F) {
      static constexpr char kDigits[] = "0123456789abcdef";
      s += "\\x";
      s += kDigits[c >> 4U];
      s += kDigits[c & 0xFU];
    } else {
      s += static_cast<char>(c);
    }
  }
  if (i == 24 && at[i] != '\n') s += "...";
  s += '\'';
  return s;
}

constexpr std::string_view kDropHead = "DROPCOUNT: dropped ";
constexpr std::string_view kDropFrame = " CAN frame";
constexpr std::string_view kDropOn = " on '";
constexpr std::string_view kDropTotal = "' socket (total drops ";
constexpr const char* kDropShape =
    "a DROPCOUNT line as candump writes it: "
    "\"DROPCOUNT: dropped N CAN frame[s] on '<iface>' socket (total drops M)\"";

inline bool starts_with(const char* p, std::string_view s) noexcept {
  return std::memcmp(p, s.data(), s.size()) == 0;
}

// (S+.F{6|9}) after the '(' at q: seconds 1..20 digits, fraction exactly 6 or 9 digits
// (canplayer insists on that too), then ") ". Returns the first byte after, or nullptr.
const char* scan_time(const char* q, std::uint64_t& sec, std::uint32_t& nsec, unsigned& n,
                      unsigned& m, Failure& failure) noexcept {
  n = run_length(Block16(q).digits());
  if (n == 16) {
    while (n < 21 && digit(q[n]) <= 9) ++n;
  }
  if (n == 0 || n > 20) [[unlikely]]
    return fail(failure, q, "1..20 decimal digits of seconds after '('");
  sec = 0;
  unsigned i = 0;
  if (n >= 8) {
    sec = eight_digits(load8(q));
    i = 8;
  }
  for (; i < n; ++i) {
    if (__builtin_mul_overflow(sec, std::uint64_t{10}, &sec) ||
        __builtin_add_overflow(sec, std::uint64_t{digit(q[i])}, &sec)) [[unlikely]]
      return fail(failure, q, "seconds that fit in 64 bits");
  }
  q += n;
  if (*q != '.') [[unlikely]]
    return fail(failure, q, "'.' after the seconds");
  ++q;
  m = run_length(Block16(q).digits());
  if (m == 6) {
    // "..DDDDDD" with the two bytes before the digits replaced by '0'.
    const std::uint64_t v = (load8(q - 2) & ~std::uint64_t{0xFFFF}) | 0x3030U;
    nsec = static_cast<std::uint32_t>(eight_digits(v)) * 1000U;
  } else if (m == 9) {
    nsec = static_cast<std::uint32_t>(eight_digits(load8(q)) * 10 + digit(q[8]));
  } else [[unlikely]] {
    return fail(failure, q, "exactly 6 or 9 fractional digits of seconds");
  }
  q += m;
  if (*q != ')') [[unlikely]]
    return fail(failure, q, "')' after the fractional seconds");
  if (q[1] != ' ') [[unlikely]]
    return fail(failure, q + 1, "' ' after the timestamp");
  return q + 2;
}

class Parser {
 public:
  Parser(CandumpLog& log, std::string_view file, const ReadOptions& opts)
      : log_(log), file_(file), opts_(opts) {}

  // Parses the lines of [p, end) that start at least kLookahead bytes before end, or all of
  // them when `last` (the final line may lack its '\n'). Returns where it stopped: the start
  // of the first line that needs more text.
  const char* block(const char* p, const char* end, bool last) {
    if (skipping_) {  // the rest of a long skipped line
      const void* nl = std::memchr(p, '\n', static_cast<std::size_t>(end - p));
      if (nl == nullptr) {
        skipped_bytes(static_cast<std::size_t>(end - p));
        return end;
      }
      p = static_cast<const char*>(nl) + 1;
      skipping_ = false;
      skipped_ = 0;
    }
    while (static_cast<std::size_t>(end - p) >= kLookahead) p = line(p, end);
    if (!last || p == end) return p;
    // The last lines: a copy with zeros behind it and a '\n' at the end.
    std::array<char, 2 * kLookahead + 1> tail{};
    auto rest = static_cast<std::size_t>(end - p);
    std::memcpy(tail.data(), p, rest);
    if (tail[rest - 1] != '\n') tail[rest++] = '\n';
    const char* q = tail.data();
    const char* const tail_end = q + rest;
    while (q < tail_end) q = line(q, tail_end);
    return end;
  }

  // Streaming: entries before this index are final (a DROPCOUNT line waits for the
  // timestamp of the next frame line).
  [[nodiscard]] std::size_t final_entries() const noexcept {
    return pending_drop_ == kNoPending ? log_.entries.size() : pending_drop_;
  }

  // Streaming: the first n entries are handed on: moved into out (whose old contents go),
  // the rest stay.
  void forget(std::size_t n, std::vector<LogEntry>& out) {
    if (last_frame_ != kNoPending && last_frame_ < n) {
      last_frame_copy_ = log_.entries[last_frame_];
      forgot_last_frame_ = true;
      last_frame_ = kNoPending;
    } else if (last_frame_ != kNoPending) {
      last_frame_ -= n;
    }
    if (pending_drop_ != kNoPending) pending_drop_ -= n;
    out.clear();
    if (n == log_.entries.size()) {
      out.swap(log_.entries);
      return;
    }
    const auto cut = log_.entries.begin() + static_cast<std::ptrdiff_t>(n);
    out.assign(log_.entries.begin(), cut);
    log_.entries.erase(log_.entries.begin(), cut);
  }

  // After the last line: DROPCOUNT lines at the end take the last frame's timestamp.
  void finish() {
    if (pending_drop_ == kNoPending) return;
    const LogEntry last = last_frame_ != kNoPending ? log_.entries[last_frame_]
                          : forgot_last_frame_      ? last_frame_copy_
                                                    : LogEntry{};
    for (std::size_t i = pending_drop_; i < log_.entries.size(); ++i) stamp(log_.entries[i], last);
    pending_drop_ = kNoPending;
  }

 private:
  // Handles the line starting at p (at least kLookahead readable bytes, or a '\n' before the
  // end); end bounds the bytes skipping may search. Returns the next line.
  const char* line(const char* p, const char* end) {
    ++line_no_;
    Failure failure;
    const char* next = nullptr;
    if (*p == '(') [[likely]] {
      next = frame_line(p, failure);
    } else if (*p == 'D' && static_cast<std::size_t>(end - p) >= 9 && starts_with(p, "DROPCOUNT")) {
      next = drop_line(p, failure);
    } else if (binary(*p)) [[unlikely]] {
      // A NUL or other control byte where a line starts: a sparse or binary file, not a log
      // whose stray lines could be ignored (a 2 GB sparse file read as "0 frames", exit 0).
      fail(failure, p, "a candump line '(time) iface frame', not binary data");
    } else {
      ++log_.ignored_lines;
      return skip_line(p, end);
    }
    if (next != nullptr) [[likely]]
      return next;
    bad_line(failure);
    return skip_line(p, end);
  }

  const char* skip_line(const char* p, const char* end) {
    const void* nl = std::memchr(p, '\n', static_cast<std::size_t>(end - p));
    if (nl != nullptr) return static_cast<const char*>(nl) + 1;
    skipping_ = true;  // continues in the next block
    skipped_bytes(static_cast<std::size_t>(end - p));
    return end;
  }

  static bool binary(char c) noexcept {
    const auto u = static_cast<unsigned char>(c);
    return (u < 0x20 && c != '\n' && c != '\r' && c != '\t') || u == 0x7F;
  }

  // A line skipped for longer than kMaxSkippedLine has no end in sight (/dev/zero, a binary
  // file): an error even with skip_bad, which would otherwise read it to its end, if any.
  void skipped_bytes(std::size_t n) {
    skipped_ += n;
    if (skipped_ > kMaxSkippedLine) [[unlikely]] {
      throw CandumpError(std::string(file_), line_no_,
                         "a line longer than " + std::to_string(kMaxSkippedLine >> 20) +
                             " MiB without a line end: not a candump log");
    }
  }

  static void stamp(LogEntry& e, const LogEntry& from) noexcept {
    e.sec = from.sec;
    e.nsec = from.nsec;
    e.frac_digits = from.frac_digits;
    e.sec_digits = from.sec_digits;
  }

  // (S+.F{6|9}) <pad><iface> <frame>[ R| T]\n
  const char* frame_line(const char* p, Failure& failure) {
    const char* q = p + 1;
    std::uint64_t sec = 0;
    std::uint32_t nsec = 0;
    unsigned n = 10;  // digits of seconds
    unsigned m = 6;   // fractional digits
    // candump's "(%010lu.%06lu) ", checked and converted at once; anything else goes the
    // general way.
    if (Block16(q).digits() == 0xFBFFU && q[10] == '.' && digit(q[16]) <= 9 && q[17] == ')' &&
        q[18] == ' ') [[likely]] {
      sec = eight_digits(load8(q)) * 100 + std::uint64_t{digit(q[8])} * 10 + digit(q[9]);
      const std::uint64_t v = (load8(q + 9) & ~std::uint64_t{0xFFFF}) | 0x3030U;
      nsec = static_cast<std::uint32_t>(eight_digits(v)) * 1000U;
      q += 19;
    } else {
      q = scan_time(q, sec, nsec, n, m, failure);
      if (q == nullptr) [[unlikely]]
        return nullptr;
    }

    // Name, right-aligned with spaces (candump's %*s).
    const char* const field = q;
    const Block16 fb(field);
    unsigned pad = run_length(fb.spaces());
    unsigned name_len = pad < 16 ? run_length(fb.name_chars() >> pad) : 0;
    if (pad + name_len >= 16) {  // a long field: byte by byte
      while (pad <= kMaxIfaceName && q[pad] == ' ') ++pad;
      name_len = 0;
      while (pad + name_len <= kMaxIfaceName && name_char(q[pad + name_len])) ++name_len;
    }
    const char* const name = q + pad;
    const std::size_t width = pad + name_len;
    if (width > kMaxIfaceName) [[unlikely]]
      return fail(failure, field, "an interface name padded to at most 64 columns");
    if (name_len == 0) [[unlikely]]
      return fail(failure, name, "an interface name");
    q = name + name_len;
    if (*q != ' ') [[unlikely]]
      return fail(failure, q, "' ' and a CAN frame after the interface name");
    ++q;

    // Filled in place: a copy of a finished stack entry would stall on store forwarding
    // (16-byte loads of freshly written bytes), and value-initialising uses `rep stos`.
    log_.entries.push_back(kBlank);
    LogEntry& e = log_.entries.back();
    q = scan_frame(q, e.frame, failure);
    if (q == nullptr) [[unlikely]] {
      log_.entries.pop_back();
      return nullptr;
    }
    if (*q != '\n') {
      if (q[0] == ' ' && q[1] == 'R' && q[2] == '\n') {
        e.dir = LogDirection::kRx;
      } else if (q[0] == ' ' && q[1] == 'T' && q[2] == '\n') {
        e.dir = LogDirection::kTx;
      } else [[unlikely]] {
        const bool remote = e.frame.remote();
        log_.entries.pop_back();
        return fail(failure, q,
                    remote ? "end of line or ' R'/' T' after the frame"
                           : "upper-case hex data, then end of line or ' R'/' T'");
      }
      q += 2;
    }
    const std::size_t iface = intern(name, name_len);
    if (iface == kNoPending) [[unlikely]] {
      log_.entries.pop_back();
      return fail(failure, name, "at most 65536 different interface names");
    }
    e.sec = sec;
    e.nsec = nsec;
    const std::int64_t t = e.t_ns();
    log_.time_steps.step(t, previous_ns_, line_no_);
    previous_ns_ = t;
    e.frac_digits = static_cast<std::uint8_t>(m);
    e.sec_digits = static_cast<std::uint8_t>(n);
    e.name_width = static_cast<std::uint8_t>(width);
    e.iface = static_cast<std::uint16_t>(iface);
    if (width > log_.iface_width) log_.iface_width = width;
    if (pending_drop_ != kNoPending) [[unlikely]] {
      for (std::size_t k = pending_drop_; k + 1 < log_.entries.size(); ++k)
        stamp(log_.entries[k], e);
      pending_drop_ = kNoPending;
    }
    last_frame_ = log_.entries.size() - 1;
    return q + 1;
  }

  // DROPCOUNT: dropped N CAN frame[s] on '<iface>' socket (total drops M)\n
  const char* drop_line(const char* p, Failure& failure) {
    if (!starts_with(p, kDropHead)) return fail(failure, p, kDropShape);
    const char* q = p + kDropHead.size();
    std::uint32_t dropped = 0;
    const char* r = scan_count(q, dropped);
    if (r == nullptr || dropped == 0)
      return fail(failure, q, "the number of dropped frames (1..4294967295, no leading zeros)");
    q = r;
    if (!starts_with(q, kDropFrame)) return fail(failure, q, kDropShape);
    q += kDropFrame.size();
    if (dropped > 1) {
      if (*q != 's') return fail(failure, q, "'frames' for more than one dropped frame");
      ++q;
    } else if (*q == 's') {
      return fail(failure, q - 5, "'frame' (no 's') for one dropped frame");
    }
    if (!starts_with(q, kDropOn)) return fail(failure, q, kDropShape);
    q += kDropOn.size();
    const char* const name = q;
    while (name_char(*q) && *q != '\'' && q - name <= static_cast<std::ptrdiff_t>(kMaxIfaceName))
      ++q;
    const auto name_len = static_cast<std::size_t>(q - name);
    if (name_len == 0 || name_len > kMaxIfaceName)
      return fail(failure, name, "an interface name of 1..64 characters in quotes");
    if (!starts_with(q, kDropTotal)) return fail(failure, q, kDropShape);
    q += kDropTotal.size();
    std::uint32_t total = 0;
    r = scan_count(q, total);
    if (r == nullptr) return fail(failure, q, "the total drops (0..4294967295, no leading zeros)");
    q = r;
    if (q[0] != ')' || q[1] != '\n') return fail(failure, q, "')' and end of line");
    const std::size_t iface = intern(name, name_len);
    if (iface == kNoPending) return fail(failure, name, "at most 65536 different interface names");
    LogEntry& e = log_.entries.emplace_back();
    e.kind = LogEntry::Kind::kDropCount;
    e.dropped = dropped;
    e.total_drops = total;
    e.iface = static_cast<std::uint16_t>(iface);
    if (pending_drop_ == kNoPending) pending_drop_ = log_.entries.size() - 1;
    return q + 2;
  }

  // Index of an interface name, added when new; kNoPending when the index space is full.
  // Names of up to 16 bytes are kept zero-padded beside the strings, so a lookup is one
  // 16-byte compare per known name, the last one used first (logs of several buses
  // alternate between a few names).
  std::size_t intern(const char* name, std::size_t len) {
#if defined(__SSE2__)
    if (len <= 16) [[likely]] {
      const __m128i a = _mm_loadu_si128(reinterpret_cast<const __m128i*>(name));
      const unsigned want = (1U << len) - 1;
      const auto same = [&](std::size_t i) noexcept {
        const __m128i b = _mm_loadu_si128(reinterpret_cast<const __m128i*>(short_names_[i].data()));
        const auto eq = static_cast<unsigned>(_mm_movemask_epi8(_mm_cmpeq_epi8(a, b)));
        return (eq & want) == want && short_len_[i] == len;
      };
      if (last_iface_ < short_names_.size() && same(last_iface_)) [[likely]]
        return last_iface_;
      for (std::size_t i = 0; i < short_names_.size(); ++i) {
        if (same(i)) return last_iface_ = i;
      }
    }
#endif
    return intern_slow(name, len);
  }

  std::size_t intern_slow(const char* name, std::size_t len) {
    auto& names = log_.interfaces;
    const std::string_view want(name, len);
    std::size_t i = 0;
    while (i < names.size() && names[i] != want) ++i;
    if (i == names.size()) {
      if (names.size() > std::numeric_limits<std::uint16_t>::max()) return kNoPending;
      names.emplace_back(want);
      if (short_names_.size() + 1 == names.size() && short_names_.size() < kShortNames) {
        // Names are added to this table in order while they are short and few.
        std::array<char, 16> padded{};
        if (len <= 16) {
          std::memcpy(padded.data(), name, len);
          short_names_.push_back(padded);
          short_len_.push_back(len);
        }
      }
    }
    return last_iface_ = i;
  }

  [[gnu::cold, gnu::noinline]] void bad_line(const Failure& failure) {
    std::string msg = "expected ";
    msg += failure.expected;
    msg += " but found ";
    msg += excerpt(failure.at);
    const char c = *failure.at;
    if (((c >= 'a' && c <= 'f') || c == 'r') && std::strstr(failure.expected, "hex") != nullptr)
      msg += " (candump writes upper case)";
    if (!opts_.skip_bad) throw CandumpError(std::string(file_), line_no_, msg);
    ++log_.bad_lines;
    if (log_.bad_line_messages.size() < opts_.max_bad_messages) {
      log_.bad_line_messages.push_back(std::string(file_) + ":" + std::to_string(line_no_) + ": " +
                                       msg);
    }
  }

  CandumpLog& log_;
  std::string_view file_;
  ReadOptions opts_;
  std::size_t line_no_ = 0;
  std::int64_t previous_ns_ = std::numeric_limits<std::int64_t>::min();  // last frame line's
  bool skipping_ = false;  // inside a skipped line that crosses blocks
  std::size_t skipped_ = 0;  // bytes of that line so far
  static constexpr std::size_t kMaxSkippedLine = std::size_t{16} << 20;
  static constexpr std::size_t kShortNames = 32;
  std::size_t last_iface_ = kNoPending;            // index of the last interface name
  std::vector<std::array<char, 16>> short_names_;  // the first names, while <= 16 bytes
  std::vector<std::size_t> short_len_;             // their lengths
  std::size_t pending_drop_ = kNoPending;  // first DROPCOUNT entry still without a timestamp
  std::size_t last_frame_ = kNoPending;    // entry of the last frame line
  LogEntry last_frame_copy_;               // that entry, once forget() dropped it
  bool forgot_last_frame_ = false;
};

// Closes on scope exit.
struct Fd {
  int fd = -1;
  ~Fd() {
    if (fd >= 0) ::close(fd);
  }
};

[[noreturn]] void throw_errno(const char* what, const std::string& path, int err) {
  throw std::runtime_error(std::string("candump: cannot ") + what + " '" + path +
                           "': " + detail::errno_text(err));
}

// Reserves entries for a text of text_bytes whose first bytes are `sample`: its line count
// scaled up, plus a fifth (a short estimate costs one reallocation, a long one only address
// space: untouched pages are never faulted in). Not size / 30 blindly: for a log of many GB
// that would ask for more address space than the machine has.
void reserve_entries(CandumpLog& log, std::size_t text_bytes, std::string_view sample) {
  std::size_t lines = 0;
  for (const char* p = sample.data(); p != nullptr && p < sample.data() + sample.size();) {
    p = static_cast<const char*>(
        std::memchr(p, '\n', sample.size() - static_cast<std::size_t>(p - sample.data())));
    if (p != nullptr) {
      ++lines;
      ++p;
    }
  }
  const double per_byte = sample.empty()
                              ? 1.0 / 30
                              : static_cast<double>(lines + 1) / static_cast<double>(sample.size());
  log.entries.reserve(static_cast<std::size_t>(per_byte * 1.2 * static_cast<double>(text_bytes)) +
                      16);
  detail::advise_huge_pages(log.entries.data(), log.entries.capacity() * sizeof(LogEntry));
}

constexpr std::size_t kChunk = std::size_t{1} << 18U;  // read and sample size [bytes]

}  // namespace

CandumpError::CandumpError(std::string file, std::size_t line, const std::string& what_expected)
    : std::runtime_error(file + ":" + std::to_string(line) + ": " + what_expected),
      file_(std::move(file)),
      line_(line) {}

CandumpLog parse_candump(std::string_view text, std::string_view name, ReadOptions opts) {
  CandumpLog log;
  reserve_entries(log, text.size(), text.substr(0, kChunk));
  Parser parser(log, name, opts);
  (void)parser.block(text.data(), text.data() + text.size(), true);
  parser.finish();
  return log;
}

bool parse_frame(std::string_view text, CanFrame& out) noexcept {
  std::array<char, kLookahead> buf{};
  if (text.size() + 1 > 160) return false;
  std::memcpy(buf.data(), text.data(), text.size());
  buf[text.size()] = '\n';
  out = CanFrame{};
  Failure failure;
  const char* q = scan_frame(buf.data(), out, failure);
  return q != nullptr && q == buf.data() + text.size();
}

namespace {

// A batch on its way from the reading thread to the caller's: the entries, and what the log
// gained meanwhile (new interface names, counts), or the error that ended the reading.
struct Batch {
  std::vector<LogEntry> entries;
  std::vector<std::string> new_names;
  std::vector<std::string> new_messages;
  std::size_t iface_width = 0;
  std::size_t bad_lines = 0;
  std::size_t ignored_lines = 0;
  TimeSteps time_steps;
  std::exception_ptr error;
  bool last = false;
};

// A bounded queue of batches between the two threads, and the batches' reused storage.
class BatchQueue {
 public:
  static constexpr std::size_t kDepth = 3;
  void push(Batch&& b) {
    std::unique_lock<std::mutex> lock(m_);
    room_.wait(lock, [&] { return q_.size() < kDepth || stop_; });
    if (stop_) return;
    q_.push_back(std::move(b));
    ready_.notify_one();
  }
  Batch pop() {
    std::unique_lock<std::mutex> lock(m_);
    ready_.wait(lock, [&] { return !q_.empty(); });
    Batch b = std::move(q_.front());
    q_.pop_front();
    room_.notify_one();
    return b;
  }
  // The consumer gave up: the producer's next push returns at once.
  void stop() {
    const std::lock_guard<std::mutex> lock(m_);
    stop_ = true;
    room_.notify_all();
  }
  [[nodiscard]] bool stopped() {
    const std::lock_guard<std::mutex> lock(m_);
    return stop_;
  }
  void recycle(std::vector<LogEntry>&& v) {
    v.clear();
    const std::lock_guard<std::mutex> lock(m_);
    if (free_.size() < kDepth + 2) free_.push_back(std::move(v));
  }
  std::vector<LogEntry> fresh() {
    const std::lock_guard<std::mutex> lock(m_);
    if (free_.empty()) return {};
    std::vector<LogEntry> v = std::move(free_.back());
    free_.pop_back();
    return v;
  }

 private:
  std::mutex m_;
  std::condition_variable ready_, room_;
  std::deque<Batch> q_;
  std::vector<std::vector<LogEntry>> free_;
  bool stop_ = false;
};

// Reads path in chunks into one reused buffer and parses them. Whole: the entries accumulate
// (sized from the file's first chunk). Streaming (queue set): each chunk's final entries go
// into the queue as a batch, so memory stays at a few chunks' entries.
void read_chunks(const std::string& path, ReadOptions opts, CandumpLog& log, BatchQueue* queue) {
  // Read in chunks into one reused buffer rather than mmap: mapping a page-cache file costs
  // page-table work per 4 KiB (measured 2x slower than read() here), and a chunk that stays
  // in the cache is parsed faster. Works for pipes and character devices too.
  Fd file;
  file.fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (file.fd < 0) throw_errno("open", path, errno);
  struct stat st {};
  if (::fstat(file.fd, &st) != 0) throw_errno("stat", path, errno);
  ::posix_fadvise(file.fd, 0, 0, POSIX_FADV_SEQUENTIAL);
  Parser parser(log, path, opts);
  const std::unique_ptr<char[]> buf(new char[kChunk + kLookahead]);
  std::size_t have = 0;  // bytes in buf not yet parsed
  bool eof = false;
  bool first = true;
  std::size_t names_sent = 0;
  std::size_t messages_sent = 0;
  const auto hand_on = [&](std::size_t n, bool last) {
    if (n == 0 && !last) return;
    Batch b;
    b.entries = queue->fresh();
    parser.forget(n, b.entries);
    if (log.entries.capacity() == 0) log.entries = queue->fresh();
    if (log.entries.capacity() == 0) log.entries.reserve(b.entries.capacity());
    b.new_names.assign(log.interfaces.begin() + static_cast<std::ptrdiff_t>(names_sent),
                       log.interfaces.end());
    names_sent = log.interfaces.size();
    b.new_messages.assign(
        log.bad_line_messages.begin() + static_cast<std::ptrdiff_t>(messages_sent),
        log.bad_line_messages.end());
    messages_sent = log.bad_line_messages.size();
    b.iface_width = log.iface_width;
    b.bad_lines = log.bad_lines;
    b.ignored_lines = log.ignored_lines;
    b.time_steps = log.time_steps;
    b.last = last;
    queue->push(std::move(b));
  };
  while (!eof) {
    if (queue != nullptr && queue->stopped()) return;
    while (have < kChunk + kLookahead) {  // fill the buffer
      const ssize_t got = ::read(file.fd, buf.get() + have, kChunk + kLookahead - have);
      if (got < 0) {
        if (errno == EINTR) continue;
        throw_errno("read", path, errno);
      }
      if (got == 0) {
        eof = true;
        break;
      }
      have += static_cast<std::size_t>(got);
    }
    if (first) {  // size the entries from the first chunk (a pipe: from it alone)
      const auto size = queue != nullptr    ? have
                        : S_ISREG(st.st_mode) ? static_cast<std::size_t>(st.st_size)
                                              : have;
      reserve_entries(log, std::max(size, have), std::string_view(buf.get(), have));
      first = false;
    }
    const char* const end = buf.get() + have;
    const char* const stop = parser.block(buf.get(), end, eof);
    have = static_cast<std::size_t>(end - stop);
    std::memmove(buf.get(), stop, have);
    if (queue != nullptr && !eof) hand_on(parser.final_entries(), false);
  }
  parser.finish();
  if (queue != nullptr) hand_on(log.entries.size(), true);
}

}  // namespace

CandumpLog read_candump_file(const std::string& path, ReadOptions opts) {
  CandumpLog log;
  read_chunks(path, opts, log, nullptr);
  return log;
}

CandumpLog stream_candump_file(const std::string& path, const EntrySink& on_batch,
                               ReadOptions opts) {
  // Two threads: this one hands batches to on_batch while the other reads and parses the
  // next ones (a trace command's work on a batch costs about what parsing it does).
  BatchQueue queue;
  std::thread reader([&] {
    CandumpLog parsed;
    try {
      read_chunks(path, opts, parsed, &queue);
    } catch (...) {
      Batch b;
      b.error = std::current_exception();
      b.last = true;
      queue.push(std::move(b));
    }
  });
  CandumpLog log;
  try {
    for (;;) {
      Batch b = queue.pop();
      if (b.error) std::rethrow_exception(b.error);
      for (auto& n : b.new_names) log.interfaces.push_back(std::move(n));
      for (auto& m : b.new_messages) log.bad_line_messages.push_back(std::move(m));
      log.iface_width = b.iface_width;
      log.bad_lines = b.bad_lines;
      log.ignored_lines = b.ignored_lines;
      log.time_steps = b.time_steps;
      log.entries.swap(b.entries);
      if (!log.entries.empty()) on_batch(log);
      queue.recycle(std::move(log.entries));
      log.entries = {};
      if (b.last) break;
    }
  } catch (...) {
    queue.stop();
    reader.join();
    throw;
  }
  reader.join();
  return log;
}

}  // namespace ilcan::drivers
