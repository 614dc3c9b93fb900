#include "ilcan/sim/pdo.hpp"

#include "ilcan/drivers/canopen.hpp"

namespace ilcan::sim {
namespace co = ilcan::drivers::canopen;

std::uint32_t check_mapping_entry(const ObjectDictionary& od, PdoDirection dir,
                                  std::uint32_t entry) noexcept {
  if (entry == 0) return 0;
  const MappingEntry e = decode_mapping(entry);
  if (e.bits > kMaxPdoBits) return co::kAbortMappingLength;
  if (const std::uint8_t d = dummy_bits(e.index); d != 0) {
    // Dummies fill bytes of an RPDO this device does not use (CiA 301 §7.4.7.1).
    return (dir == PdoDirection::kReceive && e.sub == 0 && e.bits == d)
               ? 0U
               : std::uint32_t{co::kAbortMapping};
  }
  const ObjectId id = od.find(e.index, e.sub);
  if (id == kNoObject) return co::kAbortNoObject;
  const ObjectSpec& s = od.spec(id);
  if (!s.mappable || s.type == DataType::kVisibleString) return co::kAbortMapping;
  const bool direction_ok = dir == PdoDirection::kReceive ? writable(s.access) : readable(s.access);
  if (!direction_ok) return co::kAbortMapping;
  if (e.bits != 8 * type_size(s.type)) return co::kAbortMapping;
  return 0;
}

std::uint32_t check_mapping(const ObjectDictionary& od, PdoDirection dir,
                            std::span<const std::uint32_t> entries) noexcept {
  if (entries.size() > kMaxMapEntries) return co::kAbortMappingLength;
  std::size_t bits = 0;
  for (const std::uint32_t entry : entries) {
    if (entry == 0) return co::kAbortNoObject;  // counted but never written
    if (const std::uint32_t code = check_mapping_entry(od, dir, entry); code != 0) return code;
    bits += decode_mapping(entry).bits;
  }
  return bits > kMaxPdoBits ? std::uint32_t{co::kAbortMappingLength} : 0U;
}

}  // namespace ilcan::sim
