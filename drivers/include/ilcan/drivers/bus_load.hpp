// Bus-load model: how long a frame occupies the wire, and whether a control cycle's frames fit.
//
// Frame lengths in bits, all including the 3-bit intermission (inter-frame space), so that
// back-to-back frames are spaced by exactly one frame length:
//
// Classic CAN (ISO 11898-1; Davis, Burns, Bril, Lukkien 2007, "Controller Area Network (CAN)
// schedulability analysis: refuted, revisited and revised", frame transmission time C_m):
//   stuffable part SOF..CRC sequence: L = 34 + 8n bits (11-bit id), 54 + 8n bits (29-bit id)
//   fixed tail: CRC delimiter 1, ACK slot 1, ACK delimiter 1, EOF 7, intermission 3 = 13 bits
//   unstuffed:   47 + 8n (11-bit),  67 + 8n (29-bit)
//   worst case:  L + floor((L - 1) / 4) + 13 = 55 + 10n (11-bit), 80 + 10n (29-bit)
//                (a stuff bit after the first 5 equal bits, then after every 4 more)
//   exact:       the frame's real stuff-bit count, found by building the bit stream SOF..CRC
//                (CRC-15, polynomial 0x4599, over SOF..data) and stuffing it.
//   Remote frames carry no data field: n = 0 (the DLC field still holds the requested length).
//
// CAN FD (ISO 11898-1:2015; field sizes as in Linux include/linux/can/length.h):
//   header SOF..DLC: 22 bits (11-bit id: SOF, id 11, RRS, IDE, FDF, res, BRS, ESI, DLC 4),
//                    41 bits (29-bit id: SOF, id 11, SRR, IDE, id 18, RRS, FDF, res, BRS, ESI,
//                    DLC 4)
//   dynamically stuffed part SOF..data: L = header + 8n, worst case floor((L - 1) / 4) stuff bits
//   CRC field (fixed stuffing, no dynamic stuff bits): stuff count 4 + CRC + fixed stuff bits
//     + CRC delimiter 1 = 4 + 17 + 6 + 1 = 28 bits for n <= 16, 4 + 21 + 7 + 1 = 33 for n > 16
//   tail: ACK slot 1, ACK delimiter 1, EOF 7, intermission 3 = 12 bits
//   worst case (11-bit id, n <= 16): 22 + 8n + floor((21 + 8n) / 4) + 28 + 12
//     e.g. 8 bytes with BRS at 1 / 5 Mbit/s: 32 bits at 1 Mbit/s + 115 at 5 Mbit/s = 55 us
//   With BRS the bits from ESI through the CRC delimiter go at the data bit rate (the switch
//   happens at the sample points of BRS and of the CRC delimiter; counting BRS at the nominal rate
//   and the CRC delimiter at the data rate splits those two half bits evenly). Of the worst-case
//   dynamic stuff bits, those after bits 5, 9, 13, ... that lie before BRS (floor((A - 2) / 4) for
//   an arbitration phase of A = 17 or 36 bits) go at the nominal rate, the rest at the data rate —
//   the densest stuffing maximises both counts at once, so this is the worst case.
//   The bound may overcount by one bit when a dynamic stuff bit would fall on the fixed stuff
//   bit that opens the CRC field. can-utils canframelen.c approximates FD as 5/4 of the unstuffed
//   length without stuff count and fixed stuff bits ("not correct, but close?"); this model
//   is the field-by-field one. There is no exact FD count: exact_* returns the worst case for FD.
//
// Error frames (kError) have no frame format on the wire; their length is taken as the error
// sequence a bus error puts on the bus: error flag 6 + superposed flags up to 6 + error
// delimiter 8 + intermission 3 = 23 bits at the nominal rate.
//
// Every function here is noexcept and allocation-free except describe().
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <string_view>

#include "ilcan/drivers/can_frame.hpp"

namespace ilcan::drivers {

//! Bit rates of one bus.
struct BusTiming {
  std::uint32_t bitrate = 1'000'000;  //!< nominal (arbitration) bit rate [bit/s]
  std::uint32_t fd_data_bitrate = 0;  //!< CAN FD data-phase bit rate [bit/s]; 0 = classic bus

  //! True when the bus carries CAN FD frames.
  [[nodiscard]] constexpr bool fd() const noexcept { return fd_data_bitrate != 0; }
};

//! Length of a frame in bits, split by the rate each part is sent at.
struct FrameBits {
  std::uint32_t nominal = 0;  //!< bits at the nominal bit rate [bit]
  std::uint32_t data = 0;     //!< bits at the FD data bit rate (BRS frames only) [bit]

  [[nodiscard]] constexpr std::uint32_t total() const noexcept { return nominal + data; }
};

//! Load limit a cycle's frames should stay under (fraction of the period).
inline constexpr double kDefaultLoadLimit = 0.8;
//! Tail of a classic frame after the CRC sequence: CRC delimiter, ACK slot and delimiter, EOF,
//! intermission [bit].
inline constexpr std::uint32_t kClassicTailBits = 13;
//! Intermission (inter-frame space) [bit].
inline constexpr std::uint32_t kIntermissionBits = 3;
//! Error flag + worst superposed error flags + error delimiter + intermission [bit].
inline constexpr std::uint32_t kErrorSequenceBits = 23;

//! Worst-case length with bit stuffing (see the file comment), intermission included.
[[nodiscard]] FrameBits worst_case_bits(const CanFrame& f) noexcept;

//! Length without dynamic stuff bits (FD: fixed stuff bits of the CRC field included).
[[nodiscard]] FrameBits unstuffed_bits(const CanFrame& f) noexcept;

//! Exact length of a classic frame (its real stuff bits); worst case for FD and error frames.
[[nodiscard]] FrameBits exact_bits(const CanFrame& f) noexcept;

//! Number of dynamic stuff bits in the SOF..CRC bit stream of a classic frame.
[[nodiscard]] std::uint32_t classic_stuff_bits(const CanFrame& f) noexcept;

//! CRC-15 field of a classic frame (over SOF..data, as transmitted).
[[nodiscard]] std::uint16_t classic_frame_crc(const CanFrame& f) noexcept;

//! Dynamic stuff bits a transmitter inserts into n bits (one bit per byte, 0 or 1): one of the
//! opposite value after every 5 equal bits, the stuff bit counting towards the next run.
[[nodiscard]] std::uint32_t stuff_bit_count(const std::uint8_t* bits, std::size_t n) noexcept;

//! CRC-15/CAN (poly 0x4599, init 0, no reflection, no final xor) of n bits, one bit per byte
//! (0 or 1, first transmitted first). CRC-15/CAN of the bytes "123456789", MSB first, is 0x059E.
[[nodiscard]] std::uint16_t can_crc15(const std::uint8_t* bits, std::size_t n) noexcept;

//! Time the bits take on a bus [ns], each part at its rate, each rounded to the nearest ns.
//! A zero bit rate gives 0; an FD data rate of 0 sends the data phase at the nominal rate.
[[nodiscard]] std::int64_t bits_to_ns(FrameBits bits, const BusTiming& timing) noexcept;

//! Worst-case wire time of a frame [ns], intermission included.
[[nodiscard]] std::int64_t wire_time_ns(const CanFrame& f, const BusTiming& timing) noexcept;

//! Exact wire time of a classic frame [ns] (worst case for FD), intermission included.
[[nodiscard]] std::int64_t exact_wire_time_ns(const CanFrame& f, const BusTiming& timing) noexcept;

//! Share of a control period one bus is busy with the frames of one cycle.
struct CycleLoad {
  double busy_ns = 0.0;    //!< worst-case wire time of all frames of the cycle [ns]
  double period_ns = 0.0;  //!< control period [ns]
  double fraction = 0.0;   //!< busy_ns / period_ns (infinite for a period <= 0)

  //! True when the load exceeds limit (a fraction of the period).
  [[nodiscard]] constexpr bool over(double limit = kDefaultLoadLimit) const noexcept {
    return fraction > limit;
  }
};

//! Worst-case load of one bus carrying frames every period_ns [ns].
[[nodiscard]] CycleLoad cycle_load(std::span<const CanFrame> frames, const BusTiming& timing,
                                   std::int64_t period_ns) noexcept;

//! "sim0: 1435.0 us of 1000.0 us per cycle (143.5 %), over the 80.0 % limit" (configure time).
[[nodiscard]] std::string describe(const CycleLoad& load, std::string_view bus_name,
                                   double limit = kDefaultLoadLimit);

}  // namespace ilcan::drivers
