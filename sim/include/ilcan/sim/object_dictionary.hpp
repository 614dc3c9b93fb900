// CANopen object dictionary of an emulated device (CiA 301): index/subindex → typed value with
// access rights, a PDO-mappable flag and value limits.
//
// Values are kept as little-endian bytes (the wire order of SDO and PDO payloads), so SDO
// transfers and PDO packing copy bytes and typed access converts at the edge. Entries never
// move once added: an ObjectId found at configure time stays valid for the device's life, and
// the cyclic path uses ids, not lookups.
//
// Configure time: add() allocates and throws std::invalid_argument naming the object, what was
// expected and what was found. Everything else is noexcept and allocation-free.
#pragma once

#include <cstddef>
#include <cstdint>
#include <limits>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace ilcan::sim {

//! CiA 301 basic data types the emulators use (64-bit types are not needed here).
enum class DataType : std::uint8_t {
  kBoolean,        //!< BOOLEAN, one byte 0/1
  kInteger8,       //!< INTEGER8
  kInteger16,      //!< INTEGER16
  kInteger32,      //!< INTEGER32
  kUnsigned8,      //!< UNSIGNED8
  kUnsigned16,     //!< UNSIGNED16
  kUnsigned32,     //!< UNSIGNED32
  kReal32,         //!< REAL32 (IEEE 754 single)
  kVisibleString,  //!< VISIBLE_STRING of 0..capacity bytes
};

//! Size of a value of type t [bytes]; 0 for a string (its length varies).
[[nodiscard]] constexpr std::size_t type_size(DataType t) noexcept {
  switch (t) {
    case DataType::kBoolean:
    case DataType::kInteger8:
    case DataType::kUnsigned8:
      return 1;
    case DataType::kInteger16:
    case DataType::kUnsigned16:
      return 2;
    case DataType::kInteger32:
    case DataType::kUnsigned32:
    case DataType::kReal32:
      return 4;
    case DataType::kVisibleString:
      return 0;
  }
  return 0;
}

//! True for the signed integer types.
[[nodiscard]] constexpr bool type_signed(DataType t) noexcept {
  return t == DataType::kInteger8 || t == DataType::kInteger16 || t == DataType::kInteger32;
}

//! True for the integer types (BOOLEAN included), whose limits are checked.
[[nodiscard]] constexpr bool type_integer(DataType t) noexcept {
  return t != DataType::kReal32 && t != DataType::kVisibleString;
}

//! Access rights as SDO sees them (CiA 301 "ro", "wo", "rw", "const").
enum class Access : std::uint8_t {
  kReadOnly,   //!< the device changes it, the master only reads it
  kWriteOnly,  //!< the master writes it, reading aborts 0x06010001
  kReadWrite,  //!< both
  kConst,      //!< never changes; reads like kReadOnly
};
[[nodiscard]] constexpr bool readable(Access a) noexcept { return a != Access::kWriteOnly; }
[[nodiscard]] constexpr bool writable(Access a) noexcept {
  return a == Access::kWriteOnly || a == Access::kReadWrite;
}

//! Position of an object in its dictionary (insertion order); stable for the dictionary's life.
using ObjectId = std::uint16_t;
//! The id of no object.
inline constexpr ObjectId kNoObject = std::numeric_limits<ObjectId>::max();

//! What add() needs to know about one object. Build it with the chained setters:
//!   od.add(ObjectSpec(0x6071, 0, DataType::kInteger16, Access::kReadWrite, "target
//!   torque").map());
struct ObjectSpec {
  std::uint16_t index = 0;               //!< object index
  std::uint8_t sub = 0;                  //!< subindex
  DataType type = DataType::kUnsigned8;  //!< data type
  Access access = Access::kReadOnly;     //!< SDO access
  bool mappable = false;   //!< PDO-mappable: into TPDOs when readable, RPDOs when writable
  std::int64_t value = 0;  //!< default of an integer type
  float real = 0.0F;       //!< default of a REAL32
  std::int64_t min = std::numeric_limits<std::int64_t>::min();  //!< lowest writable value
  std::int64_t max = std::numeric_limits<std::int64_t>::max();  //!< highest writable value
  std::string text;                                             //!< default of a VISIBLE_STRING
  std::size_t capacity = 0;                                     //!< longest VISIBLE_STRING [bytes]
  std::string name;                                             //!< for messages and dumps

  ObjectSpec() = default;
  ObjectSpec(std::uint16_t index_, std::uint8_t sub_, DataType type_, Access access_,
             std::string name_)
      : index(index_), sub(sub_), type(type_), access(access_), name(std::move(name_)) {}

  //! Default value (integer types).
  [[nodiscard]] ObjectSpec init(std::int64_t v) const {
    ObjectSpec s = *this;
    s.value = v;
    return s;
  }
  //! Default value (REAL32).
  [[nodiscard]] ObjectSpec init_real(float v) const {
    ObjectSpec s = *this;
    s.real = v;
    return s;
  }
  //! Default text and capacity [bytes] (VISIBLE_STRING); capacity 0 takes the text's length.
  [[nodiscard]] ObjectSpec init_text(std::string t, std::size_t cap = 0) const {
    ObjectSpec s = *this;
    s.capacity = cap == 0 ? t.size() : cap;
    s.text = std::move(t);
    return s;
  }
  //! Values an SDO or RPDO may write, inclusive (integer types).
  [[nodiscard]] ObjectSpec range(std::int64_t lo, std::int64_t hi) const {
    ObjectSpec s = *this;
    s.min = lo;
    s.max = hi;
    return s;
  }
  //! PDO-mappable.
  [[nodiscard]] ObjectSpec map() const {
    ObjectSpec s = *this;
    s.mappable = true;
    return s;
  }
};

//! The dictionary: objects in insertion order plus a sorted key table for lookups.
class ObjectDictionary {
 public:
  //! Largest value an object may hold [bytes] (the SDO server's transfer buffer size).
  static constexpr std::size_t kMaxObjectSize = 255;

  ObjectDictionary() = default;

  //! Adds an object; returns its id. Limits are clipped to the type's range.
  //! @throws std::invalid_argument for a duplicate index/subindex, min > max, a default outside
  //! the limits or the type, a mappable string, a string longer than its capacity or a capacity
  //! above kMaxObjectSize, more than 65534 objects.
  ObjectId add(const ObjectSpec& spec);

  //! Id of index:sub, kNoObject when absent.
  [[nodiscard]] ObjectId find(std::uint16_t index, std::uint8_t sub) const noexcept;
  //! True when some subindex of index exists.
  [[nodiscard]] bool has_index(std::uint16_t index) const noexcept;
  //! Id of index:sub. @throws std::out_of_range "object 0x6040:00 is not in the dictionary".
  [[nodiscard]] ObjectId require(std::uint16_t index, std::uint8_t sub) const;

  //! Number of objects.
  [[nodiscard]] std::size_t size() const noexcept { return objects_.size(); }
  //! Description of object id (id < size()).
  [[nodiscard]] const ObjectSpec& spec(ObjectId id) const noexcept { return objects_[id].spec; }
  //! Current length of object id's value [bytes].
  [[nodiscard]] std::size_t length(ObjectId id) const noexcept { return objects_[id].length; }
  //! Capacity of object id's value [bytes] (type size, or the string capacity).
  [[nodiscard]] std::size_t capacity(ObjectId id) const noexcept { return objects_[id].capacity; }
  //! The value's bytes, little endian, length(id) of them.
  [[nodiscard]] std::span<const std::uint8_t> bytes(ObjectId id) const noexcept;

  //! Integer value (BOOLEAN and integer types), sign-extended for signed types; 0 otherwise.
  [[nodiscard]] std::int64_t get(ObjectId id) const noexcept;
  //! REAL32 value; 0 for other types.
  [[nodiscard]] float get_real(ObjectId id) const noexcept;
  //! VISIBLE_STRING value; empty for other types.
  [[nodiscard]] std::string_view get_text(ObjectId id) const noexcept;

  //! Sets an integer value, truncated to the type's size (device side: no limit check).
  void set(ObjectId id, std::int64_t v) noexcept;
  //! Sets a REAL32 value.
  void set_real(ObjectId id, float v) noexcept;

  //! 0 when value (little-endian bytes) may be stored in object id, else the SDO abort code:
  //! 0x06070012 / 0x06070013 (too long / too short for the type or capacity), 0x06090031 /
  //! 0x06090032 (above max / below min). Access rights are the SDO server's business.
  [[nodiscard]] std::uint32_t validate(ObjectId id,
                                       std::span<const std::uint8_t> value) const noexcept;
  //! Stores value unchecked (a string's length becomes value.size(), clipped to capacity;
  //! a number takes the first type_size bytes, missing bytes are zero).
  void store(ObjectId id, std::span<const std::uint8_t> value) noexcept;

  //! Restores the defaults of every object with first <= index <= last.
  void restore_defaults(std::uint16_t first, std::uint16_t last) noexcept;

 private:
  struct Object {
    ObjectSpec spec;
    std::size_t offset = 0;          //!< into values_ and defaults_ [bytes]
    std::size_t capacity = 0;        //!< bytes reserved [bytes]
    std::size_t length = 0;          //!< bytes in use [bytes]
    std::size_t default_length = 0;  //!< bytes in use by the default [bytes]
  };
  [[nodiscard]] static constexpr std::uint32_t key(std::uint16_t index, std::uint8_t sub) noexcept {
    return (static_cast<std::uint32_t>(index) << 8) | sub;
  }

  std::vector<Object> objects_;
  std::vector<std::pair<std::uint32_t, ObjectId>> sorted_;  //!< (key, id), ascending key
  std::vector<std::uint8_t> values_;                        //!< current values
  std::vector<std::uint8_t> defaults_;                      //!< defaults, same layout
};

//! Little-endian bytes → integer of type t (sign-extended when signed); missing bytes are 0,
//! 0 for REAL32 and strings.
[[nodiscard]] std::int64_t decode_integer(DataType t, std::span<const std::uint8_t> bytes) noexcept;

//! "0x6040:00" for messages.
[[nodiscard]] std::string object_name(std::uint16_t index, std::uint8_t sub);

}  // namespace ilcan::sim
