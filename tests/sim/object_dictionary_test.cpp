// Object dictionary: typed little-endian storage, limits, access, defaults, configure-time errors.
#include "ilcan/sim/object_dictionary.hpp"

#include <gtest/gtest.h>

#include <array>
#include <cstdint>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "ilcan/drivers/canopen.hpp"
#include "test_options.hpp"

namespace ilcan::sim {
namespace {
namespace co = ilcan::drivers::canopen;
using T = DataType;
using A = Access;

std::vector<std::uint8_t> b(std::initializer_list<int> v) {
  std::vector<std::uint8_t> out;
  for (int x : v) out.push_back(static_cast<std::uint8_t>(x));
  return out;
}

TEST(ObjectDictionary, StoresLittleEndianAndSignExtends) {
  ObjectDictionary od;
  const ObjectId i8 = od.add(ObjectSpec(0x2000, 1, T::kInteger8, A::kReadWrite, "i8").init(-2));
  const ObjectId i16 =
      od.add(ObjectSpec(0x2000, 2, T::kInteger16, A::kReadWrite, "i16").init(-300));
  const ObjectId u32 =
      od.add(ObjectSpec(0x2000, 3, T::kUnsigned32, A::kReadOnly, "u32").init(0x80000183));
  const ObjectId r32 = od.add(ObjectSpec(0x2001, 0, T::kReal32, A::kConst, "r").init_real(3.33F));
  EXPECT_EQ(od.get(i8), -2);
  EXPECT_EQ(od.get(i16), -300);
  EXPECT_EQ(od.get(u32), 0x80000183);
  EXPECT_FLOAT_EQ(od.get_real(r32), 3.33F);
  const auto bytes = od.bytes(i16);
  ASSERT_EQ(bytes.size(), 2U);
  EXPECT_EQ(bytes[0], 0xD4);  // -300 = 0xFED4
  EXPECT_EQ(bytes[1], 0xFE);
  const auto ub = od.bytes(u32);
  EXPECT_EQ(std::vector<std::uint8_t>(ub.begin(), ub.end()), b({0x83, 0x01, 0x00, 0x80}));
  od.set(i16, 0x12345);  // truncated to the type: 0x2345
  EXPECT_EQ(od.get(i16), 0x2345);
  EXPECT_EQ(od.find(0x2000, 2), i16);
  EXPECT_EQ(od.find(0x2000, 4), kNoObject);
  EXPECT_TRUE(od.has_index(0x2000));
  EXPECT_FALSE(od.has_index(0x2002));
  EXPECT_EQ(od.require(0x2000, 3), u32);
  EXPECT_THROW((void)od.require(0x6040, 0), std::out_of_range);
}

TEST(ObjectDictionary, FindIsIndependentOfInsertionOrder) {
  ObjectDictionary od;
  std::vector<std::pair<std::uint16_t, std::uint8_t>> keys;
  std::mt19937_64 rng(ilcan::test::seed());
  for (int i = 0; i < 300; ++i) {
    const auto index = static_cast<std::uint16_t>(0x2000 + rng() % 64);
    const auto sub = static_cast<std::uint8_t>(rng() % 8);
    if (od.find(index, sub) != kNoObject) continue;
    const ObjectId id = od.add(ObjectSpec(index, sub, T::kUnsigned16, A::kReadWrite, "x").init(i));
    EXPECT_EQ(id, keys.size());
    keys.emplace_back(index, sub);
  }
  for (std::size_t i = 0; i < keys.size(); ++i)
    EXPECT_EQ(od.find(keys[i].first, keys[i].second), i);
}

TEST(ObjectDictionary, ValidateGivesTheSdoAbortCodes) {
  ObjectDictionary od;
  const ObjectId u16 =
      od.add(ObjectSpec(0x2000, 0, T::kUnsigned16, A::kReadWrite, "u16").range(10, 1000).init(10));
  const ObjectId i8 = od.add(ObjectSpec(0x2001, 0, T::kInteger8, A::kReadWrite, "i8").range(-5, 5));
  const ObjectId s =
      od.add(ObjectSpec(0x2002, 0, T::kVisibleString, A::kReadWrite, "s").init_text("ab", 4));
  EXPECT_EQ(od.validate(u16, b({0x0A, 0x00})), 0U);
  EXPECT_EQ(od.validate(u16, b({0xE8, 0x03})), 0U);  // 1000
  EXPECT_EQ(od.validate(u16, b({0xE9, 0x03})), co::kAbortValueHigh);
  EXPECT_EQ(od.validate(u16, b({0x09, 0x00})), co::kAbortValueLow);
  EXPECT_EQ(od.validate(u16, b({0x0A})), co::kAbortTooShort);
  EXPECT_EQ(od.validate(u16, b({0x0A, 0, 0})), co::kAbortTooLong);
  EXPECT_EQ(od.validate(i8, b({0xFB})), 0U);  // -5
  EXPECT_EQ(od.validate(i8, b({0xFA})), co::kAbortValueLow);
  EXPECT_EQ(od.validate(i8, b({0x06})), co::kAbortValueHigh);
  EXPECT_EQ(od.validate(s, b({'w', 'x', 'y', 'z'})), 0U);
  EXPECT_EQ(od.validate(s, b({'v', 'w', 'x', 'y', 'z'})), co::kAbortTooLong);
}

TEST(ObjectDictionary, StringsChangeLengthAndDefaultsComeBack) {
  ObjectDictionary od;
  const ObjectId s =
      od.add(ObjectSpec(0x2002, 0, T::kVisibleString, A::kReadWrite, "s").init_text("abc", 8));
  const ObjectId u = od.add(ObjectSpec(0x6000, 0, T::kUnsigned8, A::kReadWrite, "u").init(7));
  EXPECT_EQ(od.get_text(s), "abc");
  EXPECT_EQ(od.capacity(s), 8U);
  od.store(s, b({'h', 'e', 'l', 'l', 'o', '!'}));
  EXPECT_EQ(od.get_text(s), "hello!");
  EXPECT_EQ(od.length(s), 6U);
  od.store(s, {});
  EXPECT_EQ(od.get_text(s), "");
  od.set(u, 9);
  od.restore_defaults(0x6000, 0x6FFF);
  EXPECT_EQ(od.get(u), 7);
  EXPECT_EQ(od.get_text(s), "");  // outside the range: kept
  od.restore_defaults(0x0000, 0xFFFF);
  EXPECT_EQ(od.get_text(s), "abc");
}

TEST(ObjectDictionary, ConfigureTimeErrorsSayWhatAndWhere) {
  ObjectDictionary od;
  od.add(ObjectSpec(0x6040, 0, T::kUnsigned16, A::kReadWrite, "controlword"));
  try {
    od.add(ObjectSpec(0x6040, 0, T::kUnsigned16, A::kReadWrite, "again"));
    FAIL() << "duplicate accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("0x6040:00"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("duplicate"), std::string::npos) << e.what();
  }
  EXPECT_THROW(od.add(ObjectSpec(0x2000, 0, T::kUnsigned8, A::kReadWrite, "x").init(256)),
               std::invalid_argument);
  EXPECT_THROW(od.add(ObjectSpec(0x2000, 1, T::kInteger16, A::kReadWrite, "x").range(5, 1).init(5)),
               std::invalid_argument);
  EXPECT_THROW(od.add(ObjectSpec(0x2000, 2, T::kUnsigned8, A::kReadWrite, "x").range(1, 5)),
               std::invalid_argument);  // default 0 outside 1..5
  EXPECT_THROW(
      od.add(ObjectSpec(0x2000, 3, T::kVisibleString, A::kReadOnly, "x").init_text("abc", 2)),
      std::invalid_argument);
  EXPECT_THROW(
      od.add(ObjectSpec(0x2000, 4, T::kVisibleString, A::kReadOnly, "x").init_text("", 256)),
      std::invalid_argument);
  EXPECT_THROW(
      od.add(ObjectSpec(0x2000, 5, T::kVisibleString, A::kReadOnly, "x").init_text("a").map()),
      std::invalid_argument);
}

// Seeded sweep: every integer type, random values: store(bytes(v)) reads back v, validate
// agrees with the limits, decode_integer agrees with get.
TEST(ObjectDictionary, RandomValuesRoundTrip) {
  struct TypeCase {
    DataType t;
    std::int64_t lo, hi;
  };
  const std::array<TypeCase, 7> types{{{T::kBoolean, 0, 1},
                                       {T::kInteger8, -128, 127},
                                       {T::kInteger16, -32768, 32767},
                                       {T::kInteger32, INT32_MIN, INT32_MAX},
                                       {T::kUnsigned8, 0, 255},
                                       {T::kUnsigned16, 0, 65535},
                                       {T::kUnsigned32, 0, 0xFFFFFFFFLL}}};
  std::mt19937_64 rng(ilcan::test::seed());
  for (std::uint64_t n = 0; n < ilcan::test::count(); ++n) {
    const TypeCase& tc = types[rng() % types.size()];
    std::uniform_int_distribution<std::int64_t> any(tc.lo, tc.hi);
    std::int64_t a = any(rng), c = any(rng);
    if (a > c) std::swap(a, c);
    ObjectDictionary od;
    const ObjectId id = od.add(ObjectSpec(0x2000, 0, tc.t, A::kReadWrite, "x").range(a, c).init(a));
    const std::int64_t v = any(rng);
    std::array<std::uint8_t, 4> bytes{};
    for (std::size_t i = 0; i < type_size(tc.t); ++i)
      bytes[i] = static_cast<std::uint8_t>(static_cast<std::uint64_t>(v) >> (8 * i));
    const std::span<const std::uint8_t> value(bytes.data(), type_size(tc.t));
    const std::uint32_t code = od.validate(id, value);
    const std::uint32_t expected = v > c   ? std::uint32_t{co::kAbortValueHigh}
                                   : v < a ? std::uint32_t{co::kAbortValueLow}
                                           : 0U;
    ASSERT_EQ(code, expected) << "type " << static_cast<int>(tc.t) << " v " << v;
    od.store(id, value);
    ASSERT_EQ(od.get(id), v);
    ASSERT_EQ(decode_integer(tc.t, value), v);
  }
}

}  // namespace
}  // namespace ilcan::sim
