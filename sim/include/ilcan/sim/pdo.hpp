// PDO rules of CiA 301 as the device side checks them when the master configures a PDO over SDO:
// COB-ID entries (bit 31 = not valid, bit 29 = 29-bit id unsupported, restricted CAN-IDs),
// transmission types, mapping entries (exists, mappable in that direction, byte-aligned,
// length equals the object's, dummy entries in RPDOs) and the 64-bit PDO length.
//
// Mapping procedure the device enforces (CiA 301 §7.5.2.35/36), with its abort codes:
//   1. PDO COB-ID bit 31 = 1 (not valid) before the mapping changes, else 0x08000022;
//   2. mapping sub 0 = 0 before entries are written, else 0x08000022;
//   3. entries 1..8: object must exist (0x06020000) and be mappable with the entry's length
//      (0x06040041);
//   4. sub 0 = n checks entries 1..n again and their total length <= 64 bits (0x06040042);
//   5. COB-ID bit 31 = 0 makes the PDO valid; changing the CAN-ID of a valid PDO: 0x06090030.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "ilcan/sim/object_dictionary.hpp"

namespace ilcan::sim {

//! RPDO: master → device; TPDO: device → master.
enum class PdoDirection : std::uint8_t { kReceive, kTransmit };

inline constexpr std::size_t kPdoCount = 4;       //!< RPDOs and TPDOs per device (1..4)
inline constexpr std::size_t kMaxMapEntries = 8;  //!< mapping entries per PDO
inline constexpr std::size_t kMaxPdoBits = 64;    //!< classic CAN payload [bits]

//! Default of one PDO (what the device starts with and returns to on NMT reset).
struct PdoDefault {
  bool enabled = false;                //!< COB-ID bit 31 clear
  std::uint32_t cob_id = 0;            //!< CAN-ID; 0 = the predefined connection set's
  std::uint8_t transmission_type = 1;  //!< 0..240 synchronous, 254/255 event-driven
  std::uint16_t event_timer_ms = 0;    //!< sub 5 [ms], 0 = none: TPDO 254/255 period, RPDO deadline
  std::vector<std::uint32_t> mapping;  //!< entries index<<16 | sub<<8 | bits
};

//! A mapping entry taken apart.
struct MappingEntry {
  std::uint16_t index = 0;  //!< object index (1..7: dummy of a basic type)
  std::uint8_t sub = 0;     //!< subindex
  std::uint8_t bits = 0;    //!< length [bits]
};
[[nodiscard]] constexpr MappingEntry decode_mapping(std::uint32_t e) noexcept {
  return {static_cast<std::uint16_t>(e >> 16), static_cast<std::uint8_t>((e >> 8) & 0xFFU),
          static_cast<std::uint8_t>(e & 0xFFU)};
}

//! Size of a dummy mapping object 0x0002..0x0007 (I8, I16, I32, U8, U16, U32) [bits], else 0.
[[nodiscard]] constexpr std::uint8_t dummy_bits(std::uint16_t index) noexcept {
  switch (index) {
    case 0x0002:
    case 0x0005:
      return 8;
    case 0x0003:
    case 0x0006:
      return 16;
    case 0x0004:
    case 0x0007:
      return 32;
    default:
      return 0;
  }
}

//! True for a CAN-ID CiA 301 reserves (NMT, SYNC/EMCY band 0x001..0x07F, 0x101..0x180,
//! default SDO, NMT error control, 0x6E0..0x6FF, 0x780..0x7FF): no PDO may use it.
[[nodiscard]] constexpr bool restricted_can_id(std::uint32_t id) noexcept {
  return id == 0x000 || (id >= 0x001 && id <= 0x07F) || (id >= 0x101 && id <= 0x180) ||
         (id >= 0x581 && id <= 0x5FF) || (id >= 0x601 && id <= 0x67F) ||
         (id >= 0x6E0 && id <= 0x6FF) || (id >= 0x701 && id <= 0x77F) || id >= 0x780;
}

//! True for a transmission type the emulators implement (RPDO and TPDO alike): 0..240
//! synchronous, 254/255 event-driven (RTR-only 252/253 and the reserved 241..251 are not).
[[nodiscard]] constexpr bool supported_transmission_type(std::uint8_t t) noexcept {
  return t <= 240 || t == 254 || t == 255;
}

//! 0 when entry may be mapped into a PDO of direction dir, else the SDO abort code:
//! 0x06020000 no such object, 0x06040041 not mappable (not flagged, wrong direction, a string,
//! a length other than the object's, not byte-aligned, a dummy in a TPDO), 0x06040042 longer
//! than 64 bits. Entry 0 (an unused slot) is accepted.
[[nodiscard]] std::uint32_t check_mapping_entry(const ObjectDictionary& od, PdoDirection dir,
                                                std::uint32_t entry) noexcept;

//! 0 when entries, all of them, form a valid mapping (each entry as above, none 0, total
//! length <= 64 bits: else 0x06040042), else the abort code of the first problem.
[[nodiscard]] std::uint32_t check_mapping(const ObjectDictionary& od, PdoDirection dir,
                                          std::span<const std::uint32_t> entries) noexcept;

}  // namespace ilcan::sim
