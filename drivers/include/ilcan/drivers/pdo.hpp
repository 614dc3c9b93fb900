// PDO codec driven by a mapping table (CiA 301 §7.4.7.2) and ilcan's default mappings.
//
// A mapping lists objects (index, sub-index, length [bit], signedness) in the order the device's
// 0x16xx / 0x1Axx entries list them. The objects are packed back to back from bit 0 of byte 0,
// little endian (CiA 301), so entry i starts at the sum of the lengths before it. A classic
// PDO holds at most 64 bits in at most 8 entries.
//
// encode_pdo / decode_pdo are constexpr, noexcept and allocation-free; every bad input is a
// PdoStatus, never UB: a mapping that is not valid, a value count that does not match, a value
// that does not fit its entry, a frame whose length is not the mapped length, a remote/error
// frame (FD data frames of the mapped length decode like classic ones). decode_pdo does not check the COB-ID (the caller dispatches by id).
//
// Default mappings (used by the master's boot and by the emulators; n = node id):
//   drive RPDO1 0x200+n (4 bytes): controlword U16, target torque I16 [0.1 % of rated torque]
//   drive TPDO1 0x180+n (8 bytes): statusword U16, position actual I32 [counts],
//                                  torque actual I16 [0.1 % of rated torque]
//   drive TPDO2 0x280+n (4 bytes, optional): velocity actual I32 [counts/s]
//   IMU   TPDO1 0x180+n (8 bytes): acceleration x, y, z I16 [accel LSB], sample counter U16
//   IMU   TPDO2 0x280+n (8 bytes): angular rate x, y, z I16 [gyro LSB], the same sample counter
// All with transmission type 1: the TPDOs are sent after every SYNC, the RPDO takes effect at
// the next SYNC.
#pragma once

#include <algorithm>
#include <array>
#include <cstddef>
#include <cstdint>
#include <initializer_list>
#include <span>
#include <string_view>

#include "ilcan/drivers/can_frame.hpp"
#include "ilcan/drivers/canopen.hpp"

namespace ilcan::drivers::canopen {

inline constexpr std::size_t kPdoMaxEntries = 8;  //!< entries a classic PDO can carry here
inline constexpr std::uint32_t kPdoMaxBits = 64;  //!< payload of a classic PDO [bit]

//! Outcome of a PDO encode or decode.
enum class PdoStatus : std::uint8_t {
  kOk,           //!< done
  kBadMapping,   //!< the mapping is not valid (PdoMapping::valid())
  kWrongCount,   //!< encode: values.size() != entries; decode: values.size() < entries
  kOutOfRange,   //!< encode: a value does not fit its entry's bit length and signedness
  kWrongLength,  //!< decode: the frame's length is not the mapped length
  kNotData,      //!< decode: a remote or error frame
};
[[nodiscard]] constexpr std::string_view to_string(PdoStatus s) noexcept {
  switch (s) {
    case PdoStatus::kOk:
      return "ok";
    case PdoStatus::kBadMapping:
      return "invalid mapping";
    case PdoStatus::kWrongCount:
      return "wrong number of values";
    case PdoStatus::kOutOfRange:
      return "value out of range of its entry";
    case PdoStatus::kWrongLength:
      return "frame length differs from the mapped length";
    case PdoStatus::kNotData:
      return "not a classic data frame";
  }
  return "invalid";
}

//! One mapped object.
struct PdoEntry {
  std::uint16_t index = 0;  //!< object index
  std::uint8_t sub = 0;     //!< sub-index
  std::uint8_t bits = 0;    //!< length [bit], 1..64
  bool is_signed = false;   //!< two's complement (sign-extended when decoded)

  //! The value of the 0x16xx / 0x1Axx entry: index<<16 | sub<<8 | bits.
  [[nodiscard]] constexpr std::uint32_t mapping_value() const noexcept {
    return mapping_entry(index, sub, bits);
  }
  friend constexpr bool operator==(const PdoEntry&, const PdoEntry&) noexcept = default;
};

//! A PDO mapping table.
struct PdoMapping {
  std::array<PdoEntry, kPdoMaxEntries> entries{};  //!< the first count are used
  std::size_t count = 0;                           //!< number of entries (valid: <= 8)

  constexpr PdoMapping() noexcept = default;
  //! From a list; more than 8 entries make an invalid mapping (count keeps the list size).
  constexpr PdoMapping(std::initializer_list<PdoEntry> list) noexcept : count(list.size()) {
    std::size_t i = 0;
    for (const PdoEntry& e : list) {
      if (i == kPdoMaxEntries) break;
      entries[i++] = e;
    }
  }

  //! The used entries.
  [[nodiscard]] constexpr std::span<const PdoEntry> view() const noexcept {
    return {entries.data(), std::min(count, kPdoMaxEntries)};
  }
  //! Mapped length [bit].
  [[nodiscard]] constexpr std::uint32_t bits() const noexcept {
    std::uint32_t b = 0;
    for (const PdoEntry& e : view()) b += e.bits;
    return b;
  }
  //! Mapped length [bytes] = the PDO's frame length.
  [[nodiscard]] constexpr std::uint8_t length() const noexcept {
    return static_cast<std::uint8_t>((bits() + 7U) / 8U);
  }
  //! First bit of entry i in the payload [bit].
  [[nodiscard]] constexpr std::uint32_t bit_offset(std::size_t i) const noexcept {
    std::uint32_t b = 0;
    for (std::size_t k = 0; k < i && k < view().size(); ++k) b += entries[k].bits;
    return b;
  }
  //! First byte of entry i [bytes] (entries of whole bytes start on it).
  [[nodiscard]] constexpr std::size_t byte_offset(std::size_t i) const noexcept {
    return bit_offset(i) / 8U;
  }
  //! At most 8 entries, each 1..64 bits, 64 bits in all.
  [[nodiscard]] constexpr bool valid() const noexcept {
    if (count > kPdoMaxEntries) return false;
    for (const PdoEntry& e : view())
      if (e.bits == 0 || e.bits > 64) return false;
    return bits() <= kPdoMaxBits;
  }
  friend constexpr bool operator==(const PdoMapping& a, const PdoMapping& b) noexcept {
    if (a.count != b.count) return false;
    for (std::size_t i = 0; i < a.view().size(); ++i)
      if (!(a.entries[i] == b.entries[i])) return false;
    return true;
  }
};

namespace detail {
[[nodiscard]] constexpr std::uint64_t low_mask(std::uint32_t bits) noexcept {
  return bits >= 64 ? ~std::uint64_t{0} : (std::uint64_t{1} << bits) - 1U;
}
[[nodiscard]] constexpr bool fits(const PdoEntry& e, std::int64_t v) noexcept {
  if (e.bits >= 64) return true;  // a 64-bit entry carries any bit pattern
  if (e.is_signed) {
    const std::int64_t hi = static_cast<std::int64_t>(low_mask(e.bits - 1U));
    return v >= -hi - 1 && v <= hi;
  }
  return v >= 0 && static_cast<std::uint64_t>(v) <= low_mask(e.bits);
}
}  // namespace detail

//! Packs values (one per entry, in order) into out: id = cob_id, len = mapped length.
//! out is untouched unless kOk.
[[nodiscard]] constexpr PdoStatus encode_pdo(const PdoMapping& m, std::uint32_t cob_id,
                                             std::span<const std::int64_t> values,
                                             CanFrame& out) noexcept {
  if (!m.valid()) return PdoStatus::kBadMapping;
  if (values.size() != m.count) return PdoStatus::kWrongCount;
  std::uint64_t word = 0;
  std::uint32_t off = 0;
  for (std::size_t i = 0; i < m.count; ++i) {
    const PdoEntry& e = m.entries[i];
    if (!detail::fits(e, values[i])) return PdoStatus::kOutOfRange;
    word |= (static_cast<std::uint64_t>(values[i]) & detail::low_mask(e.bits)) << off;
    off += e.bits;
  }
  CanFrame f;
  f.id = cob_id & kStandardIdMask;
  f.len = m.length();
  for (std::size_t i = 0; i < f.len; ++i) f.data[i] = static_cast<std::uint8_t>(word >> (8 * i));
  out = f;
  return PdoStatus::kOk;
}

//! Unpacks a PDO into values[0..count) (sign-extended for signed entries); values untouched
//! unless kOk.
[[nodiscard, gnu::always_inline]] constexpr PdoStatus decode_pdo(const PdoMapping& m, const CanFrame& f,
                                             std::span<std::int64_t> values) noexcept {
  if (!m.valid()) return PdoStatus::kBadMapping;
  // FD data frames pass: a CAN FD bus carries the same layouts (<= 8 bytes) with BRS.
  if (f.remote() || f.error()) return PdoStatus::kNotData;
  if (f.len != m.length()) return PdoStatus::kWrongLength;
  if (values.size() < m.count) return PdoStatus::kWrongCount;
  std::uint64_t word = 0;
  for (std::size_t i = 0; i < f.len && i < kClassicMaxLen; ++i)
    word |= static_cast<std::uint64_t>(f.data[i]) << (8 * i);
  std::uint32_t off = 0;
  for (std::size_t i = 0; i < m.count; ++i) {
    const PdoEntry& e = m.entries[i];
    const std::uint64_t mask = detail::low_mask(e.bits);
    std::uint64_t raw = (word >> off) & mask;
    if (e.is_signed && e.bits < 64 && ((raw >> (e.bits - 1U)) & 1U) != 0) raw |= ~mask;
    values[i] = static_cast<std::int64_t>(raw);
    off += e.bits;
  }
  return PdoStatus::kOk;
}

// --- ilcan's default mappings ----------------------------------------------------------------

//! Drive RPDO1: controlword U16, target torque I16 [0.1 % of rated].
inline constexpr PdoMapping kDriveRpdo1Mapping{{kControlword, 0, 16, false},
                                               {kTargetTorque, 0, 16, true}};
//! Drive TPDO1: statusword U16, position actual I32 [counts], torque actual I16 [0.1 %].
inline constexpr PdoMapping kDriveTpdo1Mapping{
    {kStatusword, 0, 16, false}, {kPositionActual, 0, 32, true}, {kTorqueActual, 0, 16, true}};
//! Drive TPDO2 (optional): velocity actual I32 [counts/s].
inline constexpr PdoMapping kDriveTpdo2Mapping{{kVelocityActual, 0, 32, true}};
//! IMU TPDO1: acceleration x, y, z I16 [accel LSB], sample counter U16.
inline constexpr PdoMapping kImuTpdo1Mapping{{kImuAcceleration, 1, 16, true},
                                             {kImuAcceleration, 2, 16, true},
                                             {kImuAcceleration, 3, 16, true},
                                             {kImuSampleCounter, 0, 16, false}};
//! IMU TPDO2: angular rate x, y, z I16 [gyro LSB], the same sample counter U16.
inline constexpr PdoMapping kImuTpdo2Mapping{{kImuAngularRate, 1, 16, true},
                                             {kImuAngularRate, 2, 16, true},
                                             {kImuAngularRate, 3, 16, true},
                                             {kImuSampleCounter, 0, 16, false}};
static_assert(kDriveRpdo1Mapping.length() == 4 && kDriveTpdo1Mapping.length() == 8 &&
              kDriveTpdo2Mapping.length() == 4 && kImuTpdo1Mapping.length() == 8 &&
              kImuTpdo2Mapping.length() == 8);

//! Drive RPDO1 contents.
struct DriveRpdo1 {
  std::uint16_t controlword = 0;   //!< 0x6040
  std::int16_t target_torque = 0;  //!< 0x6071 [0.1 % of rated torque]
  friend constexpr bool operator==(const DriveRpdo1&, const DriveRpdo1&) noexcept = default;
};
//! Drive TPDO1 contents.
struct DriveTpdo1 {
  std::uint16_t statusword = 0;  //!< 0x6041
  std::int32_t position = 0;     //!< 0x6064 [counts]
  std::int16_t torque = 0;       //!< 0x6077 [0.1 % of rated torque]
  friend constexpr bool operator==(const DriveTpdo1&, const DriveTpdo1&) noexcept = default;
};
//! Drive TPDO2 contents.
struct DriveTpdo2 {
  std::int32_t velocity = 0;  //!< 0x606C [counts/s]
  friend constexpr bool operator==(const DriveTpdo2&, const DriveTpdo2&) noexcept = default;
};
//! IMU TPDO1 (acceleration) or TPDO2 (angular rate) contents.
struct ImuTpdo {
  std::array<std::int16_t, 3> xyz{};  //!< x, y, z [accel or gyro LSB]
  std::uint16_t counter = 0;          //!< 0x2102 sample counter (the same in both TPDOs)
  friend constexpr bool operator==(const ImuTpdo&, const ImuTpdo&) noexcept = default;
};

[[nodiscard]] constexpr CanFrame encode_drive_rpdo1(std::uint8_t node,
                                                    const DriveRpdo1& p) noexcept {
  const std::array<std::int64_t, 2> v{p.controlword, p.target_torque};
  CanFrame f;
  (void)encode_pdo(kDriveRpdo1Mapping, rpdo_id(1, node), v, f);  // in range by type
  return f;
}
[[nodiscard]] constexpr PdoStatus decode_drive_rpdo1(const CanFrame& f, DriveRpdo1& p) noexcept {
  std::array<std::int64_t, 2> v{};
  const PdoStatus s = decode_pdo(kDriveRpdo1Mapping, f, v);
  if (s == PdoStatus::kOk) {
    p.controlword = static_cast<std::uint16_t>(v[0]);
    p.target_torque = static_cast<std::int16_t>(v[1]);
  }
  return s;
}
[[nodiscard]] constexpr CanFrame encode_drive_tpdo1(std::uint8_t node,
                                                    const DriveTpdo1& p) noexcept {
  const std::array<std::int64_t, 3> v{p.statusword, p.position, p.torque};
  CanFrame f;
  (void)encode_pdo(kDriveTpdo1Mapping, tpdo_id(1, node), v, f);
  return f;
}
[[nodiscard]] constexpr PdoStatus decode_drive_tpdo1(const CanFrame& f, DriveTpdo1& p) noexcept {
  std::array<std::int64_t, 3> v{};
  const PdoStatus s = decode_pdo(kDriveTpdo1Mapping, f, v);
  if (s == PdoStatus::kOk) {
    p.statusword = static_cast<std::uint16_t>(v[0]);
    p.position = static_cast<std::int32_t>(v[1]);
    p.torque = static_cast<std::int16_t>(v[2]);
  }
  return s;
}
[[nodiscard]] constexpr CanFrame encode_drive_tpdo2(std::uint8_t node,
                                                    const DriveTpdo2& p) noexcept {
  const std::array<std::int64_t, 1> v{p.velocity};
  CanFrame f;
  (void)encode_pdo(kDriveTpdo2Mapping, tpdo_id(2, node), v, f);
  return f;
}
[[nodiscard]] constexpr PdoStatus decode_drive_tpdo2(const CanFrame& f, DriveTpdo2& p) noexcept {
  std::array<std::int64_t, 1> v{};
  const PdoStatus s = decode_pdo(kDriveTpdo2Mapping, f, v);
  if (s == PdoStatus::kOk) p.velocity = static_cast<std::int32_t>(v[0]);
  return s;
}
//! IMU TPDO n (1: acceleration, 2: angular rate) of node.
[[nodiscard]] constexpr CanFrame encode_imu_tpdo(int n, std::uint8_t node,
                                                 const ImuTpdo& p) noexcept {
  const std::array<std::int64_t, 4> v{p.xyz[0], p.xyz[1], p.xyz[2], p.counter};
  CanFrame f;
  (void)encode_pdo(n == 2 ? kImuTpdo2Mapping : kImuTpdo1Mapping, tpdo_id(n == 2 ? 2 : 1, node), v,
                   f);
  return f;
}
//! Either IMU TPDO (both have the same layout).
[[nodiscard]] constexpr PdoStatus decode_imu_tpdo(const CanFrame& f, ImuTpdo& p) noexcept {
  std::array<std::int64_t, 4> v{};
  const PdoStatus s = decode_pdo(kImuTpdo1Mapping, f, v);
  if (s == PdoStatus::kOk) {
    for (std::size_t i = 0; i < 3; ++i) p.xyz[i] = static_cast<std::int16_t>(v[i]);
    p.counter = static_cast<std::uint16_t>(v[3]);
  }
  return s;
}

}  // namespace ilcan::drivers::canopen
