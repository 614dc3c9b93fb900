// Bus-load model; the formulas and their sources are in bus_load.hpp.
#include "ilcan/drivers/bus_load.hpp"

#include <algorithm>
#include <array>
#include <cstdio>
#include <limits>

namespace ilcan::drivers {
namespace {

// Longest classic SOF..CRC stream: 29-bit id, 8 data bytes: 39 + 64 + 15 bits.
constexpr std::size_t kMaxClassicStreamBits = 39 + 64 + 15;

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

struct BitStream {
  std::array<std::uint8_t, kMaxClassicStreamBits> bits{};  //!< one bit per byte, SOF first
  std::size_t n = 0;                                       //!< bits used
  std::uint16_t crc = 0;                                   //!< CRC-15 of SOF..data
};

// SOF..CRC sequence of a classic frame, as transmitted (before stuffing). The CRC runs bit by
// bit over SOF..DLC and byte by byte over the data bytes (they are the next 8 message bits).
BitStream classic_stream(const CanFrame& f) noexcept {
  BitStream s;
  std::uint8_t* out = s.bits.data();
  std::size_t n = 0;
  const auto put = [&](std::uint32_t value, unsigned width) noexcept {
    for (unsigned i = width; i-- > 0;) out[n++] = static_cast<std::uint8_t>((value >> i) & 1U);
  };
  const std::uint32_t rtr = f.remote() ? 1U : 0U;
  put(0, 1);  // SOF
  if (f.extended()) {
    const std::uint32_t id = f.id & kExtendedIdMask;
    put(id >> 18, 11);  // base id
    put(1, 1);          // SRR (recessive)
    put(1, 1);          // IDE (recessive: extended)
    put(id & 0x3FFFFU, 18);
    put(rtr, 1);
    put(0, 2);  // r1, r0
  } else {
    put(f.id & kStandardIdMask, 11);
    put(rtr, 1);
    put(0, 2);  // IDE (dominant: standard), r0
  }
  put(classic_dlc(f), 4);
  std::uint32_t crc = can_crc15(out, n);
  const std::uint32_t bytes = classic_data_bytes(f);
  for (std::uint32_t i = 0; i < bytes; ++i) {
    put(f.data[i], 8);
    crc = (kCrc15Table[((crc >> 7) ^ f.data[i]) & 0xFFU] ^ (crc << 8)) & 0x7FFFU;
  }
  s.crc = static_cast<std::uint16_t>(crc);
  put(crc, 15);
  s.n = n;
  return s;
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

std::uint16_t classic_frame_crc(const CanFrame& f) noexcept { return classic_stream(f).crc; }

std::uint32_t classic_stuff_bits(const CanFrame& f) noexcept {
  const BitStream s = classic_stream(f);
  return stuff_bit_count(s.bits.data(), s.n);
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
