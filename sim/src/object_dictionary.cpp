#include "ilcan/sim/object_dictionary.hpp"

#include <algorithm>
#include <bit>
#include <cstdio>
#include <stdexcept>

#include "ilcan/drivers/canopen.hpp"

namespace ilcan::sim {
namespace co = ilcan::drivers::canopen;

namespace {

//! Range of an integer type.
std::pair<std::int64_t, std::int64_t> type_range(DataType t) noexcept {
  switch (t) {
    case DataType::kBoolean:
      return {0, 1};
    case DataType::kInteger8:
      return {-128, 127};
    case DataType::kInteger16:
      return {-32768, 32767};
    case DataType::kInteger32:
      return {std::numeric_limits<std::int32_t>::min(), std::numeric_limits<std::int32_t>::max()};
    case DataType::kUnsigned8:
      return {0, 0xFF};
    case DataType::kUnsigned16:
      return {0, 0xFFFF};
    case DataType::kUnsigned32:
      return {0, 0xFFFFFFFFLL};
    case DataType::kReal32:
    case DataType::kVisibleString:
      break;
  }
  return {0, 0};
}

//! Little-endian bytes → integer of type t (sign-extended when signed).
std::int64_t decode_int(DataType t, const std::uint8_t* p) noexcept {
  const std::size_t n = type_size(t);
  std::uint64_t u = 0;
  for (std::size_t i = 0; i < n; ++i) u |= static_cast<std::uint64_t>(p[i]) << (8 * i);
  if (type_signed(t) && n > 0 && n < 8) {
    const std::uint64_t sign = std::uint64_t{1} << (8 * n - 1);
    if ((u & sign) != 0) u |= ~((sign << 1) - 1);
  }
  return static_cast<std::int64_t>(u);
}

void encode_int(std::int64_t v, std::size_t n, std::uint8_t* p) noexcept {
  const auto u = static_cast<std::uint64_t>(v);
  for (std::size_t i = 0; i < n; ++i) p[i] = static_cast<std::uint8_t>(u >> (8 * i));
}

[[noreturn]] void fail(const ObjectSpec& s, const std::string& what) {
  throw std::invalid_argument("object dictionary: " + object_name(s.index, s.sub) + " '" + s.name +
                              "': " + what);
}

}  // namespace

std::int64_t decode_integer(DataType t, std::span<const std::uint8_t> bytes) noexcept {
  if (!type_integer(t)) return 0;
  std::uint8_t buf[4] = {0, 0, 0, 0};
  for (std::size_t i = 0; i < bytes.size() && i < 4; ++i) buf[i] = bytes[i];
  return decode_int(t, buf);
}

std::string object_name(std::uint16_t index, std::uint8_t sub) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "0x%04X:%02X", static_cast<unsigned>(index),
                static_cast<unsigned>(sub));
  return buf;
}

ObjectId ObjectDictionary::add(const ObjectSpec& spec) {
  if (objects_.size() >= kNoObject) fail(spec, "expected at most 65534 objects, found more");
  const std::uint32_t k = key(spec.index, spec.sub);
  const auto pos = std::lower_bound(sorted_.begin(), sorted_.end(), k,
                                    [](const auto& e, std::uint32_t kk) { return e.first < kk; });
  if (pos != sorted_.end() && pos->first == k)
    fail(spec, "expected a new index:sub, found a duplicate");

  Object o;
  o.spec = spec;
  if (spec.type == DataType::kVisibleString) {
    if (spec.mappable) fail(spec, "expected a mappable object to be a number, found a string");
    if (spec.capacity > kMaxObjectSize) {
      fail(spec, "expected a capacity of at most " + std::to_string(kMaxObjectSize) +
                     " bytes, found " + std::to_string(spec.capacity));
    }
    if (spec.text.size() > spec.capacity) {
      fail(spec, "expected a default of at most " + std::to_string(spec.capacity) +
                     " bytes, found " + std::to_string(spec.text.size()));
    }
    o.capacity = spec.capacity;
    o.default_length = spec.text.size();
  } else {
    o.capacity = type_size(spec.type);
    o.default_length = o.capacity;
    if (type_integer(spec.type)) {
      const auto [lo, hi] = type_range(spec.type);
      o.spec.min = std::max(spec.min, lo);
      o.spec.max = std::min(spec.max, hi);
      if (o.spec.min > o.spec.max) {
        fail(spec, "expected min <= max, found min " + std::to_string(spec.min) + " > max " +
                       std::to_string(spec.max) + " (after clipping to the type)");
      }
      if (spec.value < o.spec.min || spec.value > o.spec.max) {
        fail(spec, "expected a default in " + std::to_string(o.spec.min) + ".." +
                       std::to_string(o.spec.max) + ", found " + std::to_string(spec.value));
      }
    }
  }
  o.offset = values_.size();
  o.length = o.default_length;
  values_.resize(values_.size() + o.capacity, 0);
  defaults_.resize(defaults_.size() + o.capacity, 0);
  std::uint8_t* d = defaults_.data() + o.offset;
  if (spec.type == DataType::kVisibleString) {
    std::copy(spec.text.begin(), spec.text.end(), d);
  } else if (spec.type == DataType::kReal32) {
    encode_int(std::bit_cast<std::uint32_t>(spec.real), 4, d);
  } else {
    encode_int(spec.value, o.capacity, d);
  }
  std::copy(d, d + o.capacity, values_.data() + o.offset);

  const auto id = static_cast<ObjectId>(objects_.size());
  objects_.push_back(std::move(o));
  sorted_.insert(pos, {k, id});
  return id;
}

ObjectId ObjectDictionary::find(std::uint16_t index, std::uint8_t sub) const noexcept {
  const std::uint32_t k = key(index, sub);
  const auto pos = std::lower_bound(sorted_.begin(), sorted_.end(), k,
                                    [](const auto& e, std::uint32_t kk) { return e.first < kk; });
  return (pos != sorted_.end() && pos->first == k) ? pos->second : kNoObject;
}

bool ObjectDictionary::has_index(std::uint16_t index) const noexcept {
  const std::uint32_t k = key(index, 0);
  const auto pos = std::lower_bound(sorted_.begin(), sorted_.end(), k,
                                    [](const auto& e, std::uint32_t kk) { return e.first < kk; });
  return pos != sorted_.end() && (pos->first >> 8) == index;
}

ObjectId ObjectDictionary::require(std::uint16_t index, std::uint8_t sub) const {
  const ObjectId id = find(index, sub);
  if (id == kNoObject)
    throw std::out_of_range("object " + object_name(index, sub) + " is not in the dictionary");
  return id;
}

std::span<const std::uint8_t> ObjectDictionary::bytes(ObjectId id) const noexcept {
  const Object& o = objects_[id];
  return {values_.data() + o.offset, o.length};
}

std::int64_t ObjectDictionary::get(ObjectId id) const noexcept {
  const Object& o = objects_[id];
  if (!type_integer(o.spec.type)) return 0;
  return decode_int(o.spec.type, values_.data() + o.offset);
}

float ObjectDictionary::get_real(ObjectId id) const noexcept {
  const Object& o = objects_[id];
  if (o.spec.type != DataType::kReal32) return 0.0F;
  return std::bit_cast<float>(
      static_cast<std::uint32_t>(decode_int(DataType::kUnsigned32, values_.data() + o.offset)));
}

std::string_view ObjectDictionary::get_text(ObjectId id) const noexcept {
  const Object& o = objects_[id];
  if (o.spec.type != DataType::kVisibleString) return {};
  return {reinterpret_cast<const char*>(values_.data() + o.offset), o.length};
}

void ObjectDictionary::set(ObjectId id, std::int64_t v) noexcept {
  Object& o = objects_[id];
  if (!type_integer(o.spec.type)) return;
  encode_int(v, o.capacity, values_.data() + o.offset);
}

void ObjectDictionary::set_real(ObjectId id, float v) noexcept {
  Object& o = objects_[id];
  if (o.spec.type != DataType::kReal32) return;
  encode_int(std::bit_cast<std::uint32_t>(v), 4, values_.data() + o.offset);
}

std::uint32_t ObjectDictionary::validate(ObjectId id,
                                         std::span<const std::uint8_t> value) const noexcept {
  const Object& o = objects_[id];
  if (o.spec.type == DataType::kVisibleString)
    return value.size() > o.capacity ? std::uint32_t{co::kAbortTooLong} : 0U;
  if (value.size() > o.capacity) return co::kAbortTooLong;
  if (value.size() < o.capacity) return co::kAbortTooShort;
  if (!type_integer(o.spec.type)) return 0;
  const std::int64_t v = decode_int(o.spec.type, value.data());
  if (v > o.spec.max) return co::kAbortValueHigh;
  if (v < o.spec.min) return co::kAbortValueLow;
  return 0;
}

void ObjectDictionary::store(ObjectId id, std::span<const std::uint8_t> value) noexcept {
  Object& o = objects_[id];
  std::uint8_t* p = values_.data() + o.offset;
  const std::size_t n = std::min(value.size(), o.capacity);
  std::copy_n(value.data(), n, p);
  std::fill(p + n, p + o.capacity, std::uint8_t{0});
  if (o.spec.type == DataType::kVisibleString) o.length = n;
}

void ObjectDictionary::restore_defaults(std::uint16_t first, std::uint16_t last) noexcept {
  for (Object& o : objects_) {
    if (o.spec.index < first || o.spec.index > last) continue;
    std::copy_n(defaults_.data() + o.offset, o.capacity, values_.data() + o.offset);
    o.length = o.default_length;
  }
}

}  // namespace ilcan::sim
