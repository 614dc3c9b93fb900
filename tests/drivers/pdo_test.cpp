// PDO codec: hand-worked frames of the default mappings, bit-level packing, every error status,
// and seeded random mappings against a bit-by-bit reference packer.
#include "ilcan/drivers/pdo.hpp"

#include <gtest/gtest.h>

#include <array>
#include <random>
#include <vector>

#include "canopen_test_support.hpp"
#include "test_options.hpp"

namespace ilcan::drivers::canopen {
namespace {

using test_support::frame;
using test_support::text;

static_assert(noexcept(encode_pdo(kDriveRpdo1Mapping, 0, {}, std::declval<CanFrame&>())));
static_assert(noexcept(decode_pdo(kDriveRpdo1Mapping, CanFrame{}, {})));
static_assert(noexcept(encode_drive_rpdo1(1, {})));
static_assert(noexcept(decode_drive_tpdo1(CanFrame{}, std::declval<DriveTpdo1&>())));
static_assert(noexcept(decode_imu_tpdo(CanFrame{}, std::declval<ImuTpdo&>())));

// The codec is constexpr: RPDO1 of node 3 with controlword 0x000F and torque -10.0 % (-100).
constexpr CanFrame kRpdo = encode_drive_rpdo1(3, {0x000F, -100});
static_assert(kRpdo.id == 0x203 && kRpdo.len == 4 && kRpdo.data[0] == 0x0F && kRpdo.data[1] == 0 &&
              kRpdo.data[2] == 0x9C && kRpdo.data[3] == 0xFF);

TEST(Pdo, DefaultMappingEntriesAndOffsets) {
  const auto t1 = kDriveTpdo1Mapping.view();
  ASSERT_EQ(t1.size(), 3U);
  EXPECT_EQ(t1[0].mapping_value(), 0x60410010U);
  EXPECT_EQ(t1[1].mapping_value(), 0x60640020U);
  EXPECT_EQ(t1[2].mapping_value(), 0x60770010U);
  EXPECT_EQ(kDriveTpdo1Mapping.byte_offset(0), 0U);
  EXPECT_EQ(kDriveTpdo1Mapping.byte_offset(1), 2U);
  EXPECT_EQ(kDriveTpdo1Mapping.byte_offset(2), 6U);
  EXPECT_EQ(kDriveRpdo1Mapping.view()[0].mapping_value(), 0x60400010U);
  EXPECT_EQ(kDriveRpdo1Mapping.view()[1].mapping_value(), 0x60710010U);
  EXPECT_EQ(kDriveTpdo2Mapping.view()[0].mapping_value(), 0x606C0020U);
  EXPECT_EQ(kImuTpdo1Mapping.view()[0].mapping_value(), 0x21000110U);
  EXPECT_EQ(kImuTpdo1Mapping.view()[2].mapping_value(), 0x21000310U);
  EXPECT_EQ(kImuTpdo1Mapping.view()[3].mapping_value(), 0x21020010U);
  EXPECT_EQ(kImuTpdo2Mapping.view()[1].mapping_value(), 0x21010210U);
  EXPECT_EQ(kImuTpdo2Mapping.view()[3].mapping_value(), 0x21020010U);
}

TEST(Pdo, DriveFramesMatchHandWorkedBytes) {
  EXPECT_EQ(text(encode_drive_rpdo1(3, {0x000F, -100})), "203#0F009CFF");
  EXPECT_EQ(text(encode_drive_tpdo1(3, {0x0627, -2, 300})), "183#2706FEFFFFFF2C01");
  EXPECT_EQ(text(encode_drive_tpdo2(3, {100000})), "283#A0860100");

  DriveTpdo1 t;
  ASSERT_EQ(decode_drive_tpdo1(frame("183#2706FEFFFFFF2C01"), t), PdoStatus::kOk);
  EXPECT_EQ(t, (DriveTpdo1{0x0627, -2, 300}));
  DriveRpdo1 r;
  ASSERT_EQ(decode_drive_rpdo1(frame("203#0F009CFF"), r), PdoStatus::kOk);
  EXPECT_EQ(r, (DriveRpdo1{0x000F, -100}));
  DriveTpdo2 v;
  ASSERT_EQ(decode_drive_tpdo2(frame("283#6079FEFF"), v), PdoStatus::kOk);
  EXPECT_EQ(v.velocity, -100000);
}

TEST(Pdo, ImuFramesMatchHandWorkedBytes) {
  const ImuTpdo a{{1, -1, 16384}, 0xBEEF};
  EXPECT_EQ(text(encode_imu_tpdo(1, 20, a)), "194#0100FFFF0040EFBE");
  EXPECT_EQ(text(encode_imu_tpdo(2, 20, a)), "294#0100FFFF0040EFBE");
  ImuTpdo b;
  ASSERT_EQ(decode_imu_tpdo(frame("294#0100FFFF0040EFBE"), b), PdoStatus::kOk);
  EXPECT_EQ(b, a);
}

TEST(Pdo, PacksBitFieldsLsbFirst) {
  const PdoMapping m{{0x2000, 1, 1, false}, {0x2000, 2, 3, true}, {0x2000, 3, 12, false}};
  EXPECT_EQ(m.bits(), 16U);
  EXPECT_EQ(m.length(), 2);
  EXPECT_EQ(m.bit_offset(2), 4U);
  const std::array<std::int64_t, 3> in{1, -3, 0xABC};
  CanFrame f;
  ASSERT_EQ(encode_pdo(m, 0x321, in, f), PdoStatus::kOk);
  EXPECT_EQ(text(f), "321#CBAB");  // 1 | (0b101 << 1) | (0xABC << 4) = 0xABCB
  std::array<std::int64_t, 3> out{};
  ASSERT_EQ(decode_pdo(m, f, out), PdoStatus::kOk);
  EXPECT_EQ(out, in);
  // 13 bits take 2 bytes.
  const PdoMapping odd{{0x2000, 1, 13, false}};
  EXPECT_EQ(odd.length(), 2);
}

TEST(Pdo, SixtyFourBitEntries) {
  const PdoMapping s{{0x2000, 1, 64, true}};
  const PdoMapping u{{0x2000, 1, 64, false}};
  const std::array<std::int64_t, 1> minus_one{-1};
  CanFrame f;
  ASSERT_EQ(encode_pdo(s, 0x181, minus_one, f), PdoStatus::kOk);
  EXPECT_EQ(text(f), "181#FFFFFFFFFFFFFFFF");
  ASSERT_EQ(encode_pdo(u, 0x181, minus_one, f), PdoStatus::kOk);  // bit pattern
  std::array<std::int64_t, 1> out{};
  ASSERT_EQ(decode_pdo(u, f, out), PdoStatus::kOk);
  EXPECT_EQ(out[0], -1);
  const std::array<std::int64_t, 1> min{INT64_MIN};
  ASSERT_EQ(encode_pdo(s, 0x181, min, f), PdoStatus::kOk);
  EXPECT_EQ(text(f), "181#0000000000000080");
  ASSERT_EQ(decode_pdo(s, f, out), PdoStatus::kOk);
  EXPECT_EQ(out[0], INT64_MIN);
}

TEST(Pdo, ValuesOutOfRangeAreRefusedAndFrameUntouched) {
  const PdoMapping m{{0x2000, 1, 16, true}, {0x2000, 2, 16, false}, {0x2000, 3, 8, false}};
  CanFrame f = frame("7FF#AA");
  const CanFrame before = f;
  struct Case {
    std::array<std::int64_t, 3> v;
    PdoStatus want;
  };
  const std::vector<Case> cases{
      {{32767, 65535, 255}, PdoStatus::kOk},   {{-32768, 0, 0}, PdoStatus::kOk},
      {{32768, 0, 0}, PdoStatus::kOutOfRange}, {{-32769, 0, 0}, PdoStatus::kOutOfRange},
      {{0, -1, 0}, PdoStatus::kOutOfRange},    {{0, 65536, 0}, PdoStatus::kOutOfRange},
      {{0, 0, 256}, PdoStatus::kOutOfRange},   {{0, 0, -1}, PdoStatus::kOutOfRange},
  };
  for (const Case& k : cases) {
    f = before;
    EXPECT_EQ(encode_pdo(m, 0x200, k.v, f), k.want) << k.v[0] << " " << k.v[1] << " " << k.v[2];
    if (k.want != PdoStatus::kOk) {
      EXPECT_EQ(f, before);
    }
  }
}

TEST(Pdo, WrongCountsAreStatuses) {
  CanFrame f;
  const std::array<std::int64_t, 1> one{1};
  const std::array<std::int64_t, 3> three{1, 2, 3};
  EXPECT_EQ(encode_pdo(kDriveRpdo1Mapping, 0x201, one, f), PdoStatus::kWrongCount);
  EXPECT_EQ(encode_pdo(kDriveRpdo1Mapping, 0x201, three, f), PdoStatus::kWrongCount);
  std::array<std::int64_t, 2> two{};
  EXPECT_EQ(decode_pdo(kDriveTpdo1Mapping, frame("183#2706FEFFFFFF2C01"), two),
            PdoStatus::kWrongCount);
  std::array<std::int64_t, 8> many{};
  EXPECT_EQ(decode_pdo(kDriveTpdo1Mapping, frame("183#2706FEFFFFFF2C01"), many), PdoStatus::kOk)
      << "a larger scratch is fine";
  EXPECT_EQ(many[1], -2);
}

TEST(Pdo, WrongLengthAndNonDataFramesAreStatuses) {
  DriveTpdo1 t{1, 2, 3};
  EXPECT_EQ(decode_drive_tpdo1(frame("183#2706FEFFFFFF2C"), t), PdoStatus::kWrongLength);
  EXPECT_EQ(decode_drive_tpdo1(frame("183#"), t), PdoStatus::kWrongLength);
  EXPECT_EQ(t, (DriveTpdo1{1, 2, 3})) << "untouched";
  DriveRpdo1 r{7, 8};
  EXPECT_EQ(decode_drive_rpdo1(frame("203#0F009CFF00000000"), r), PdoStatus::kWrongLength);
  EXPECT_EQ(r, (DriveRpdo1{7, 8}));
  CanFrame remote = frame("183#");
  remote.flags = kRemote;
  remote.len = 8;
  EXPECT_EQ(decode_drive_tpdo1(remote, t), PdoStatus::kNotData);
  // A CAN FD bus (config/fd.yaml) carries the same layouts in FD frames: they decode.
  CanFrame fd = frame("183#2706FEFFFFFF2C01");
  fd.flags = kFd;
  fd.fd_flags = kBrs;
  DriveTpdo1 from_fd;
  EXPECT_EQ(decode_drive_tpdo1(fd, from_fd), PdoStatus::kOk);
  EXPECT_EQ(from_fd.statusword, 0x0627);
  CanFrame err = frame("183#2706FEFFFFFF2C01");
  err.flags = kError;
  EXPECT_EQ(decode_drive_tpdo1(err, t), PdoStatus::kNotData);
  // A corrupt len beyond 8 (never from a bus, but no UB either).
  CanFrame big = frame("183#2706FEFFFFFF2C01");
  big.len = 64;
  EXPECT_EQ(decode_drive_tpdo1(big, t), PdoStatus::kWrongLength);
}

TEST(Pdo, InvalidMappingsAreRefused) {
  const PdoMapping nine{{1, 1, 8, false}, {1, 2, 8, false}, {1, 3, 8, false},
                        {1, 4, 8, false}, {1, 5, 8, false}, {1, 6, 8, false},
                        {1, 7, 8, false}, {1, 8, 8, false}, {1, 9, 1, false}};
  EXPECT_EQ(nine.count, 9U);
  EXPECT_FALSE(nine.valid());
  const PdoMapping zero{{1, 1, 0, false}};
  EXPECT_FALSE(zero.valid());
  const PdoMapping too_long{{1, 1, 64, false}, {1, 2, 1, false}};
  EXPECT_FALSE(too_long.valid());
  const PdoMapping empty{};
  EXPECT_TRUE(empty.valid());
  EXPECT_EQ(empty.length(), 0);
  CanFrame f;
  std::array<std::int64_t, 9> v{};
  EXPECT_EQ(encode_pdo(nine, 0x181, v, f), PdoStatus::kBadMapping);
  EXPECT_EQ(decode_pdo(zero, frame("181#00"), v), PdoStatus::kBadMapping);
  EXPECT_EQ(encode_pdo(too_long, 0x181, std::span<const std::int64_t>(v.data(), 2), f),
            PdoStatus::kBadMapping);
  EXPECT_EQ(to_string(PdoStatus::kWrongLength), "frame length differs from the mapped length");
}

// Reference packer: one bit at a time.
CanFrame reference_pack(const PdoMapping& m, std::uint32_t id, const std::vector<std::int64_t>& v) {
  CanFrame f;
  f.id = id;
  f.len = m.length();
  std::uint32_t bit = 0;
  for (std::size_t i = 0; i < m.count; ++i) {
    const auto u = static_cast<std::uint64_t>(v[i]);
    for (std::uint32_t b = 0; b < m.entries[i].bits; ++b, ++bit)
      if ((u >> b) & 1U)
        f.data[bit / 8] = static_cast<std::uint8_t>(f.data[bit / 8] | (1U << (bit % 8)));
  }
  return f;
}

TEST(Pdo, RandomMappingsRoundTripAndMatchReferencePacker) {
  std::mt19937_64 rng(ilcan::test::seed());
  for (std::uint64_t k = 0; k < ilcan::test::count(); ++k) {
    PdoMapping m;
    std::uint32_t left = 64;
    const std::size_t n = std::uniform_int_distribution<std::size_t>(1, 8)(rng);
    for (std::size_t i = 0; i < n && left > 0; ++i) {
      const auto bits = static_cast<std::uint8_t>(
          std::uniform_int_distribution<std::uint32_t>(1, std::min<std::uint32_t>(left, 64))(rng));
      m.entries[m.count++] = {static_cast<std::uint16_t>(0x2000 + i), 0, bits, (rng() & 1) != 0};
      left -= bits;
    }
    ASSERT_TRUE(m.valid());
    std::vector<std::int64_t> v(m.count);
    for (std::size_t i = 0; i < m.count; ++i) {
      const PdoEntry& e = m.entries[i];
      const std::uint64_t r = rng();
      if (e.bits == 64) {
        v[i] = static_cast<std::int64_t>(r);
      } else if (e.is_signed) {
        const std::int64_t half = std::int64_t{1} << (e.bits - 1);
        v[i] = static_cast<std::int64_t>(r & ((std::uint64_t{1} << e.bits) - 1)) - half;
      } else {
        v[i] = static_cast<std::int64_t>(r & ((std::uint64_t{1} << e.bits) - 1));
      }
    }
    CanFrame f;
    const auto id = static_cast<std::uint32_t>(0x180 + (k % 0x7F));
    ASSERT_EQ(encode_pdo(m, id, v, f), PdoStatus::kOk);
    ASSERT_EQ(f, reference_pack(m, id, v)) << "case " << k << " seed " << ilcan::test::seed();
    std::array<std::int64_t, 8> out{};
    ASSERT_EQ(decode_pdo(m, f, out), PdoStatus::kOk);
    for (std::size_t i = 0; i < m.count; ++i) ASSERT_EQ(out[i], v[i]) << "entry " << i;
    // Any other length is refused.
    CanFrame g = f;
    g.len = static_cast<std::uint8_t>(std::uniform_int_distribution<int>(0, 8)(rng));
    EXPECT_EQ(decode_pdo(m, g, out) == PdoStatus::kOk, g.len == f.len);
  }
}

TEST(Pdo, RandomDriveValuesRoundTrip) {
  std::mt19937_64 rng(ilcan::test::seed() + 1);
  for (std::uint64_t k = 0; k < ilcan::test::count(); ++k) {
    const DriveTpdo1 t{static_cast<std::uint16_t>(rng()), static_cast<std::int32_t>(rng()),
                       static_cast<std::int16_t>(rng())};
    DriveTpdo1 back;
    ASSERT_EQ(decode_drive_tpdo1(encode_drive_tpdo1(7, t), back), PdoStatus::kOk);
    ASSERT_EQ(back, t);
    const DriveRpdo1 r{static_cast<std::uint16_t>(rng()), static_cast<std::int16_t>(rng())};
    DriveRpdo1 rb;
    ASSERT_EQ(decode_drive_rpdo1(encode_drive_rpdo1(7, r), rb), PdoStatus::kOk);
    ASSERT_EQ(rb, r);
    const ImuTpdo a{{static_cast<std::int16_t>(rng()), static_cast<std::int16_t>(rng()),
                     static_cast<std::int16_t>(rng())},
                    static_cast<std::uint16_t>(rng())};
    ImuTpdo ab;
    ASSERT_EQ(decode_imu_tpdo(encode_imu_tpdo(1, 20, a), ab), PdoStatus::kOk);
    ASSERT_EQ(ab, a);
  }
}

}  // namespace
}  // namespace ilcan::drivers::canopen
