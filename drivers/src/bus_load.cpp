// Bus-load model; the formulas and their sources are in bus_load.hpp.
#include "ilcan/drivers/bus_load.hpp"

#include <algorithm>
#include <array>
#include <cstdio>
#include <limits>

namespace ilcan::drivers {
namespace {

constexpr std::uint32_t kClassicStdStuffable = 34;  // SOF..CRC without data, 11-bit id [bit]
constexpr std::uint32_t kClassicExtStuffable = 54;  // SOF..CRC without data, 29-bit id [bit]
constexpr std::uint32_t kFdStdHeader = 22;          // SOF..DLC, 11-bit id [bit]
constexpr std::uint32_t kFdExtHeader = 41;          // SOF..DLC, 29-bit id [bit]
constexpr std::uint32_t kFdStdArbitration = 17;     // SOF..BRS, 11-bit id [bit]
constexpr std::uint32_t kFdExtArbitration = 36;     // SOF..BRS, 29-bit id [bit]
constexpr std::uint32_t kFdCrc17Field = 28;         // stuff count, CRC-17, fixed stuff, delim
constexpr std::uint32_t kFdCrc21Field = 33;         // stuff count, CRC-21, fixed stuff, delim
constexpr std::uint32_t kFdTail = 12;               // ACK slot, ACK delim, EOF, intermission

// Worst-case dynamic stuff bits in a stream of len bits: after bit 5, then every 4 bits.
constexpr std::uint32_t worst_stuff(std::uint32_t len) noexcept {
  return len == 0 ? 0 : (len - 1) / 4;
}

// Data bytes a classic frame puts on the wire (remote frames: none).
std::uint32_t classic_data_bytes(const CanFrame& f) noexcept {
  if (f.remote()) return 0;
  return f.len < kClassicMaxLen ? f.len : static_cast<std::uint32_t>(kClassicMaxLen);
}

// Value of the 4-bit DLC field of a classic frame.
std::uint32_t classic_dlc(const CanFrame& f) noexcept {
  if (f.len >= kClassicMaxLen && f.len8_dlc > kClassicMaxLen && f.len8_dlc <= 15) return f.len8_dlc;
  return f.len < kClassicMaxLen ? f.len : static_cast<std::uint32_t>(kClassicMaxLen);
}

// Payload bytes of an FD frame on the wire: len rounded up to a valid FD length.
std::uint32_t fd_data_bytes(const CanFrame& f) noexcept {
  const std::size_t n = f.len < kFdMaxLen ? f.len : kFdMaxLen;
  return fd_dlc_to_len(fd_len_to_dlc(n));
}

// CRC-15 register after 8 zero-input steps from v in its top 8 bits: the byte-wise table.
constexpr std::array<std::uint16_t, 256> make_crc15_table() noexcept {
  std::array<std::uint16_t, 256> t{};
  for (std::uint32_t v = 0; v < 256; ++v) {
    std::uint32_t crc = v << 7;
    for (int i = 0; i < 8; ++i)
      crc = ((crc << 1) ^ ((crc & 0x4000U) != 0 ? 0x4599U : 0U)) & 0x7FFFU;
    t[v] = static_cast<std::uint16_t>(crc);
  }
  return t;
}
constexpr std::array<std::uint16_t, 256> kCrc15Table = make_crc15_table();

// Bit stuffing, a byte at a time. The stuffing state after any prefix of the stream is the
// last bit on the wire and the length of its run (0..4; a stuff bit starts a run of 1), coded
// last * 5 + run; the start state 0 (run 0) lets the first bit start a run whatever it is. One
// table entry is eight steps of stuff_bit_count's rule from a state: the next state and the
// stuff bits inserted (at most 2: a stuff bit needs 4 more equal bits to trigger the next).
struct StuffStep {
  std::uint8_t state = 0;    //!< state after the byte
  std::uint8_t stuffed = 0;  //!< stuff bits inserted in (or right after) the byte
};
constexpr int kStuffStates = 10;

constexpr StuffStep stuff_bits_step(std::uint32_t state, std::uint32_t value,
                                    unsigned width) noexcept {
  std::uint32_t last = state / 5;
  std::uint32_t run = state % 5;
  std::uint32_t stuffed = 0;
  for (unsigned i = width; i-- > 0;) {
    const std::uint32_t b = (value >> i) & 1U;
    run = b == last ? run + 1 : 1;
    last = b;
    if (run == 5) {  // a stuff bit of !b follows: it is the last bit now, a run of 1
      ++stuffed;
      last ^= 1U;
      run = 1;
    }
  }
  return {static_cast<std::uint8_t>(last * 5 + run), static_cast<std::uint8_t>(stuffed)};
}

constexpr std::array<std::array<StuffStep, 256>, kStuffStates> make_stuff_table() noexcept {
  std::array<std::array<StuffStep, 256>, kStuffStates> t{};
  for (std::uint32_t s = 0; s < kStuffStates; ++s)
    for (std::uint32_t v = 0; v < 256; ++v) t[s][v] = stuff_bits_step(s, v, 8);
  return t;
}
constexpr std::array<std::array<StuffStep, 256>, kStuffStates> kStuffTable = make_stuff_table();

//! Counts the stuff bits of a stream fed MSB first in fields of up to 32 bits: whole bytes
//! through kStuffTable, the last < 8 bits one by one. Same count as stuff_bit_count on the
//! stream's bits (tests/drivers/bus_load_test.cpp checks it on random frames).
class StuffCounter {
 public:
  void put(std::uint32_t value, unsigned width) noexcept {
    const std::uint64_t v = width == 32 ? value : value & ((1U << width) - 1U);
    acc_ = (acc_ << width) | v;
    n_ += width;
    while (n_ >= 8) {
      n_ -= 8;
      const StuffStep e = kStuffTable[state_][(acc_ >> n_) & 0xFFU];
      state_ = e.state;
      stuffed_ += e.stuffed;
    }
    acc_ &= (1U << n_) - 1U;
  }
  [[nodiscard]] std::uint32_t finish() const noexcept {
    return stuffed_ + stuff_bits_step(state_, static_cast<std::uint32_t>(acc_), n_).stuffed;
  }

 private:
  std::uint64_t acc_ = 0;  //!< the last n_ < 8 bits fed, not yet counted
  unsigned n_ = 0;
  std::uint32_t state_ = 0;
  std::uint32_t stuffed_ = 0;
};

//! CRC-15 register after `bytes` message bytes v (most significant first) from register crc.
constexpr std::uint32_t crc15_bytes(std::uint32_t crc, std::uint64_t v, unsigned bytes) noexcept {
  for (unsigned i = bytes; i-- > 0;) {
    const auto byte = static_cast<std::uint32_t>((v >> (8 * i)) & 0xFFU);
    crc = (kCrc15Table[((crc >> 7) ^ byte) & 0xFFU] ^ (crc << 8)) & 0x7FFFU;
  }
  return crc;
}

//! SOF..DLC of a classic frame as one number (SOF the most significant bit) and its width.
struct Header {
  std::uint64_t bits = 0;
  unsigned width = 0;
};

Header classic_header(const CanFrame& f) noexcept {
  const std::uint64_t rtr = f.remote() ? 1U : 0U;
  const std::uint64_t dlc = classic_dlc(f);
  if (f.extended()) {
    const std::uint64_t id = f.id & kExtendedIdMask;
    // SOF, base id (11), SRR = 1, IDE = 1 (extended), id extension (18), RTR, r1, r0, DLC (4)
    return {((id >> 18) << 27) | (3ULL << 25) | ((id & 0x3FFFFU) << 7) | (rtr << 6) | dlc, 39};
  }
  // SOF, id (11), RTR, IDE = 0 (standard), r0, DLC (4)
  return {(static_cast<std::uint64_t>(f.id & kStandardIdMask) << 7) | (rtr << 6) | dlc, 19};
}

// CRC-15 of SOF..data: a zero register stays zero over leading zero bits, so the header runs
// through the byte table padded to whole bytes on the left; the data bytes follow.
std::uint32_t classic_crc(const CanFrame& f, const Header& hd) noexcept {
  std::uint32_t crc = crc15_bytes(0, hd.bits, (hd.width + 7) / 8);
  const std::uint32_t bytes = classic_data_bytes(f);
  for (std::uint32_t i = 0; i < bytes; ++i) crc = crc15_bytes(crc, f.data[i], 1);
  return crc;
}

}  // namespace

std::uint16_t can_crc15(const std::uint8_t* bits, std::size_t n) noexcept {
  // ISO 11898-1 shift-register form: CRC_NXT = bit XOR CRC_RG(14); shift; XOR poly if set.
  // Written without data-dependent branches: random payloads would mispredict every bit.
  std::uint32_t crc = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const std::uint32_t next = (bits[i] & 1U) ^ ((crc >> 14) & 1U);
    crc = ((crc << 1) & 0x7FFFU) ^ (0x4599U & (0U - next));
  }
  return static_cast<std::uint16_t>(crc);
}

std::uint32_t stuff_bit_count(const std::uint8_t* bits, std::size_t n) noexcept {
  // The stuff bit starts the next run, so "00000 1111 0000 1111 ..." stuffs every 4 bits.
  // A stuff bit is also inserted after the stream's last bit when it completes a run.
  std::uint32_t stuffed = 0;
  std::uint32_t last = 2;
  std::uint32_t run = 0;
  for (std::size_t i = 0; i < n; ++i) {
    // Arithmetic instead of branches: on random payloads a branch would mispredict often.
    const std::uint32_t b = bits[i] & 1U;
    run = (run & (0U - static_cast<std::uint32_t>(b == last))) + 1;  // run + 1, or 1 on a change
    last = b;
    const auto hit = static_cast<std::uint32_t>(run == 5);  // insert a stuff bit of !b:
    stuffed += hit;
    last ^= hit;     // it is the last bit now
    run -= 4 * hit;  // and a run of 1
  }
  return stuffed;
}

std::uint16_t classic_frame_crc(const CanFrame& f) noexcept {
  return static_cast<std::uint16_t>(classic_crc(f, classic_header(f)));
}

// The simulated bus asks this for every frame it carries: the byte-table path above, not the
// one-bit-per-byte stream of stuff_bit_count (≈ 10× the work).
std::uint32_t classic_stuff_bits(const CanFrame& f) noexcept {
  const Header hd = classic_header(f);
  StuffCounter sc;
  sc.put(static_cast<std::uint32_t>(hd.bits >> 32), hd.width > 32 ? hd.width - 32 : 0);
  sc.put(static_cast<std::uint32_t>(hd.bits), hd.width > 32 ? 32 : hd.width);
  const std::uint32_t bytes = classic_data_bytes(f);
  for (std::uint32_t i = 0; i < bytes; ++i) sc.put(f.data[i], 8);
  sc.put(classic_crc(f, hd), 15);
  return sc.finish();
}

FrameBits unstuffed_bits(const CanFrame& f) noexcept {
  if (f.error()) return {kErrorSequenceBits, 0};
  if (!f.fd()) {
    const std::uint32_t base = f.extended() ? kClassicExtStuffable : kClassicStdStuffable;
    return {base + 8 * classic_data_bytes(f) + kClassicTailBits, 0};
  }
  const std::uint32_t n = fd_data_bytes(f);
  const std::uint32_t arb = f.extended() ? kFdExtArbitration : kFdStdArbitration;
  const std::uint32_t header = f.extended() ? kFdExtHeader : kFdStdHeader;
  const std::uint32_t data_phase =
      (header - arb) + 8 * n + (n <= 16 ? kFdCrc17Field : kFdCrc21Field);
  if ((f.fd_flags & kBrs) == 0) return {arb + data_phase + kFdTail, 0};
  return {arb + kFdTail, data_phase};
}

FrameBits worst_case_bits(const CanFrame& f) noexcept {
  if (f.error()) return {kErrorSequenceBits, 0};
  if (!f.fd()) {
    const std::uint32_t base = f.extended() ? kClassicExtStuffable : kClassicStdStuffable;
    const std::uint32_t stuffable = base + 8 * classic_data_bytes(f);
    return {stuffable + worst_stuff(stuffable) + kClassicTailBits, 0};
  }
  const std::uint32_t n = fd_data_bytes(f);
  const std::uint32_t arb = f.extended() ? kFdExtArbitration : kFdStdArbitration;
  const std::uint32_t header = f.extended() ? kFdExtHeader : kFdStdHeader;
  const std::uint32_t stuffable = header + 8 * n;
  const std::uint32_t stuff_total = worst_stuff(stuffable);
  // Stuff bits after bits 5, 9, ... strictly before the last arbitration bit (BRS).
  const std::uint32_t stuff_arb = arb >= 6 ? (arb - 2) / 4 : 0;
  const std::uint32_t crc_field = n <= 16 ? kFdCrc17Field : kFdCrc21Field;
  if ((f.fd_flags & kBrs) == 0) return {stuffable + stuff_total + crc_field + kFdTail, 0};
  return {arb + stuff_arb + kFdTail, (stuffable - arb) + (stuff_total - stuff_arb) + crc_field};
}

FrameBits exact_bits(const CanFrame& f) noexcept {
  if (f.error() || f.fd()) return worst_case_bits(f);
  FrameBits b = unstuffed_bits(f);
  b.nominal += classic_stuff_bits(f);
  return b;
}

std::int64_t bits_to_ns(FrameBits bits, const BusTiming& timing) noexcept {
  if (timing.bitrate == 0) return 0;
  const auto to_ns = [](std::uint64_t n, std::uint64_t rate) {
    return static_cast<std::int64_t>((n * 1'000'000'000ULL + rate / 2) / rate);
  };
  const std::uint32_t data_rate =
      timing.fd_data_bitrate != 0 ? timing.fd_data_bitrate : timing.bitrate;
  return to_ns(bits.nominal, timing.bitrate) + (bits.data != 0 ? to_ns(bits.data, data_rate) : 0);
}

std::int64_t wire_time_ns(const CanFrame& f, const BusTiming& timing) noexcept {
  return bits_to_ns(worst_case_bits(f), timing);
}

std::int64_t exact_wire_time_ns(const CanFrame& f, const BusTiming& timing) noexcept {
  return bits_to_ns(exact_bits(f), timing);
}

CycleLoad cycle_load(std::span<const CanFrame> frames, const BusTiming& timing,
                     std::int64_t period_ns) noexcept {
  CycleLoad load;
  std::int64_t busy = 0;
  for (const CanFrame& f : frames) busy += wire_time_ns(f, timing);
  load.busy_ns = static_cast<double>(busy);
  load.period_ns = static_cast<double>(period_ns);
  load.fraction =
      period_ns > 0 ? load.busy_ns / load.period_ns : std::numeric_limits<double>::infinity();
  return load;
}

std::string describe(const CycleLoad& load, std::string_view bus_name, double limit) {
  std::array<char, 160> buf{};
  const int n = std::snprintf(buf.data(), buf.size(),
                              ": %.1f us of %.1f us per cycle (%.1f %%), %s the %.1f %% limit",
                              load.busy_ns / 1e3, load.period_ns / 1e3, load.fraction * 100.0,
                              load.over(limit) ? "over" : "within", limit * 100.0);
  std::string s(bus_name);
  if (n > 0) s.append(buf.data(), std::min(static_cast<std::size_t>(n), buf.size() - 1));
  return s;
}

}  // namespace ilcan::drivers
