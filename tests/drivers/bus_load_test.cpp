// Bus-load model: frame lengths against published formulas (Davis et al. 2007, facts.md),
// against can-utils' exact count, against a second, string-based CAN encoder in this file,
// and the cycle budgets of facts.md.
#include "ilcan/drivers/bus_load.hpp"

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "test_options.hpp"

namespace ilcan::drivers {
namespace {

constexpr BusTiming k1M{1'000'000, 0};
constexpr BusTiming k1M5M{1'000'000, 5'000'000};

CanFrame classic(std::uint32_t id, std::vector<std::uint8_t> bytes, bool ext = false,
                 bool rtr = false) {
  CanFrame f;
  f.id = id;
  f.flags = static_cast<std::uint8_t>((ext ? kExtended : 0) | (rtr ? kRemote : 0));
  f.len = static_cast<std::uint8_t>(bytes.size());
  for (std::size_t i = 0; i < bytes.size() && !rtr; ++i) f.data[i] = bytes[i];
  return f;
}

CanFrame fd(std::uint32_t id, std::size_t len, bool brs, bool ext = false) {
  CanFrame f;
  f.id = id;
  f.flags = static_cast<std::uint8_t>(kFd | (ext ? kExtended : 0));
  f.fd_flags = brs ? kBrs : 0;
  f.len = static_cast<std::uint8_t>(len);
  for (std::size_t i = 0; i < len; ++i) f.data[i] = static_cast<std::uint8_t>(i * 37U + 5U);
  return f;
}

// ---- A second encoder, written differently: strings of '0'/'1', CRC by long division. -------

std::string field(std::uint32_t v, int width) {
  std::string s;
  for (int i = width - 1; i >= 0; --i) s += ((v >> i) & 1U) != 0 ? '1' : '0';
  return s;
}

// Remainder of m(x)·x^15 mod g(x), g = x^15+x^14+x^10+x^8+x^7+x^4+x^3+1 (0x4599 plus x^15).
std::string crc15_by_division(const std::string& message) {
  const std::string g = "1100010110011001";
  std::string r = message + std::string(15, '0');
  for (std::size_t i = 0; i + g.size() <= r.size(); ++i) {
    if (r[i] != '1') continue;
    for (std::size_t j = 0; j < g.size(); ++j) r[i + j] = (r[i + j] == g[j]) ? '0' : '1';
  }
  return r.substr(r.size() - 15);
}

std::string stream_sof_to_crc(const CanFrame& f) {
  std::string s = "0";  // SOF
  const std::string rtr = f.remote() ? "1" : "0";
  if (f.extended()) {
    s += field(f.id >> 18, 11) + "11" + field(f.id & 0x3FFFFU, 18) + rtr + "00";
  } else {
    s += field(f.id, 11) + rtr + "00";
  }
  s += field(f.len8_dlc != 0 ? f.len8_dlc : f.len, 4);
  if (!f.remote())
    for (std::size_t i = 0; i < f.len; ++i) s += field(f.data[i], 8);
  return s + crc15_by_division(s);
}

// Insert a stuff bit wherever 5 equal bits start at or after the last insertion, rescanning.
std::string stuff_by_rescan(std::string s) {
  std::size_t from = 0;
  for (;;) {
    std::size_t hit = std::string::npos;
    for (std::size_t i = from; i + 5 <= s.size(); ++i) {
      if (s.compare(i, 5, std::string(5, s[i])) == 0) {
        hit = i;
        break;
      }
    }
    if (hit == std::string::npos) return s;
    s.insert(s.begin() + static_cast<std::ptrdiff_t>(hit + 5), s[hit] == '0' ? '1' : '0');
    from = hit + 5;
  }
}

// The receiver's rule: after 5 equal bits the next one is a stuff bit (of the other value).
bool destuffs_to(const std::string& stuffed, const std::string& original) {
  std::string out;
  char last = 'x';
  int run = 0;
  for (std::size_t i = 0; i < stuffed.size(); ++i) {
    const char c = stuffed[i];
    out += c;
    run = (c == last) ? run + 1 : 1;
    last = c;
    if (run == 5) {
      if (i + 1 == stuffed.size()) break;  // a stuff bit after the last bit is not in here
      if (stuffed[i + 1] == c) return false;
      ++i;
      last = stuffed[i];
      run = 1;
    }
  }
  return out == original;
}

std::vector<std::uint8_t> bits_of(const std::string& s) {
  std::vector<std::uint8_t> v;
  for (char c : s) v.push_back(c == '1' ? 1 : 0);
  return v;
}

// ---- CRC and stuffing primitives ------------------------------------------------------------

TEST(BusLoad, Crc15CheckValueOfTheCrcCatalogue) {
  // CRC-15/CAN of the ASCII bytes "123456789" is 0x059E (Greg Cook's CRC catalogue).
  const std::string msg = "123456789";
  std::string bits;
  for (char c : msg) bits += field(static_cast<std::uint8_t>(c), 8);
  const auto v = bits_of(bits);
  EXPECT_EQ(can_crc15(v.data(), v.size()), 0x059E);
  EXPECT_EQ(crc15_by_division(bits), field(0x059E, 15));
}

TEST(BusLoad, WorstCaseStuffingIsAttainedByTheAdversarialStream) {
  // "00000 1111 0000 1111 ...": the stuff bit starts each next run, so one per 4 bits after
  // the first 5: floor((L - 1) / 4), the count behind 55 + 10n.
  std::string adversarial = "00000";
  while (adversarial.size() < 200) adversarial += adversarial.back() == '0' ? "1111" : "0000";
  for (std::size_t len = 1; len <= 200; ++len) {
    const auto v = bits_of(adversarial.substr(0, len));
    EXPECT_EQ(stuff_bit_count(v.data(), v.size()), (len - 1) / 4) << "len " << len;
  }
  // All zeros: a stuff bit after every 5 (the stuff bit breaks the run): floor(L / 5).
  for (std::size_t len = 1; len <= 100; ++len) {
    const std::vector<std::uint8_t> z(len, 0);
    EXPECT_EQ(stuff_bit_count(z.data(), z.size()), len / 5) << "len " << len;
  }
  const std::vector<std::uint8_t> alternating{0, 1, 0, 1, 0, 1, 0, 1, 0, 1};
  EXPECT_EQ(stuff_bit_count(alternating.data(), alternating.size()), 0U);
}

// ---- Classic frame lengths ------------------------------------------------------------------

TEST(BusLoad, ClassicWorstCaseAndUnstuffedMatchTheFormulas) {
  for (std::uint8_t n = 0; n <= 8; ++n) {
    const CanFrame s = classic(0x123, std::vector<std::uint8_t>(n, 0xA5));
    const CanFrame e = classic(0x1234567, std::vector<std::uint8_t>(n, 0xA5), true);
    EXPECT_EQ(worst_case_bits(s).total(), 55U + 10U * n);
    EXPECT_EQ(worst_case_bits(e).total(), 80U + 10U * n);
    EXPECT_EQ(unstuffed_bits(s).total(), 47U + 8U * n);
    EXPECT_EQ(unstuffed_bits(e).total(), 67U + 8U * n);
    EXPECT_EQ(worst_case_bits(s).data, 0U);
    // Remote frames carry no data field whatever length they request.
    const CanFrame r = classic(0x123, std::vector<std::uint8_t>(n, 0), false, true);
    EXPECT_EQ(worst_case_bits(r).total(), 55U);
    EXPECT_EQ(unstuffed_bits(r).total(), 47U);
  }
}

TEST(BusLoad, EightByteFrameIs135MicrosecondsAt1Mbit) {
  const CanFrame f = classic(0x181, {1, 2, 3, 4, 5, 6, 7, 8});
  EXPECT_EQ(wire_time_ns(f, k1M), 135'000);
  EXPECT_EQ(wire_time_ns(f, BusTiming{500'000, 0}), 270'000);
  EXPECT_EQ(wire_time_ns(f, BusTiming{125'000, 0}), 1'080'000);
  // At most ~7400 such frames per second (facts.md).
  EXPECT_EQ(1'000'000'000 / wire_time_ns(f, k1M), 7407);
}

TEST(BusLoad, ExactMatchesCanUtilsCflExact) {
  // Values printed by can-utils canframelen.c, can_frame_length(CFL_EXACT), for these frames
  // (run once outside the repo; not a copy of its code). A 2'000'000-frame random comparison
  // of classic data frames agreed on every frame.
  struct Case {
    std::uint32_t id;
    bool ext;
    std::vector<std::uint8_t> data;
    std::uint32_t bits;
  };
  const std::vector<Case> cases = {
      {0x000, false, {}, 53},
      {0x7FF, false, {0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF}, 126},
      {0x123, false, {0x11, 0x22, 0x33, 0x44, 0x55, 0x66, 0x77, 0x88}, 112},
      {0x181, false, {1, 2, 3, 4, 5, 6, 7, 8}, 120},
      {0x201, false, {0x10, 0x27, 0x00, 0x00}, 86},
      {0x080, false, {}, 51},
      {0x12345678, true, {0xDE, 0xAD, 0xBE, 0xEF, 0x00, 0x01, 0x02, 0x03}, 138},
      {0x1FFFFFFF, true, {}, 74},
      {0x00000000, true, {0, 0, 0, 0, 0, 0, 0, 0}, 150},
  };
  for (const Case& c : cases) {
    const CanFrame f = classic(c.id, c.data, c.ext);
    EXPECT_EQ(exact_bits(f).total(), c.bits) << std::hex << "id 0x" << c.id;
    EXPECT_EQ(exact_wire_time_ns(f, k1M), 1000 * static_cast<std::int64_t>(c.bits));
  }
}

TEST(BusLoad, HandCheckedFrameNeedsNoStuffBits) {
  // id 0x085, data AA AA 55 55 55 55 55 55. Fields (no run longer than 4 anywhere, also across
  // field borders):
  //   SOF 0 | id 00010000101 | RTR 0 | IDE 0 | r0 0 | DLC 1000 |
  //   10101010 10101010 01010101 01010101 01010101 01010101 01010101 01010101 |
  //   CRC 001010001001101 (0x144D)
  // The longest runs: SOF + top of the id "0000" (4), "10|001000" (3).
  const CanFrame f = classic(0x085, {0xAA, 0xAA, 0x55, 0x55, 0x55, 0x55, 0x55, 0x55});
  const std::string expected =
      "0"
      "00010000101"
      "0"
      "00"
      "1000"
      "10101010"
      "10101010"
      "01010101"
      "01010101"
      "01010101"
      "01010101"
      "01010101"
      "01010101"
      "001010001001101";
  EXPECT_EQ(stream_sof_to_crc(f), expected);
  EXPECT_EQ(classic_frame_crc(f), 0x144D);
  EXPECT_EQ(classic_stuff_bits(f), 0U);
  EXPECT_EQ(exact_bits(f).total(), unstuffed_bits(f).total());
  EXPECT_EQ(exact_bits(f).total(), 47U + 64U);
  // One bit flipped to make a run of 5 costs exactly one stuff bit: 0x55 -> 0x41 in the last
  // byte gives "...0100 0001" -> "00000" and a new CRC; the second encoder must agree.
  CanFrame g = f;
  g.data[7] = 0x41;
  const std::string sg = stream_sof_to_crc(g);
  EXPECT_EQ(classic_stuff_bits(g), stuff_by_rescan(sg).size() - sg.size());
  EXPECT_GE(classic_stuff_bits(g), 1U);
}

TEST(BusLoad, AllZeroFrameStuffsEveryFifthBit) {
  // id 0, no data: 34 zero bits (CRC of zeros is 0) -> stuff bits after bits 5, 10, ..., 30.
  const CanFrame f = classic(0x000, {});
  EXPECT_EQ(stream_sof_to_crc(f), std::string(34, '0'));
  EXPECT_EQ(classic_stuff_bits(f), 6U);
  EXPECT_EQ(exact_bits(f).total(), 53U);
}

TEST(BusLoad, RemoteFrameSendsDlcButNoData) {
  CanFrame r = classic(0x701, {}, false, true);
  r.len = 8;  // requests 8 bytes: DLC 1000 on the wire, no data field
  EXPECT_EQ(unstuffed_bits(r).total(), 47U);
  const std::string s = stream_sof_to_crc(r);
  EXPECT_EQ(s.size(), 34U);
  EXPECT_EQ(exact_bits(r).total(), 47U + (stuff_by_rescan(s).size() - s.size()));
}

TEST(BusLoad, ExactLiesBetweenUnstuffedAndWorstCaseAndMatchesSecondEncoder) {
  std::mt19937_64 rng(test::seed());
  for (std::uint64_t k = 0; k < test::count(); ++k) {
    const bool ext = (rng() & 1U) != 0;
    const bool rtr = rng() % 8 == 0;
    const auto n = static_cast<std::uint8_t>(rng() % 9);
    std::vector<std::uint8_t> data(n);
    const unsigned style = static_cast<unsigned>(rng() % 3);  // random, 00/FF-heavy, sparse
    for (auto& b : data) {
      const auto r = static_cast<std::uint8_t>(rng());
      b = style == 0 ? r : style == 1 ? ((r & 1U) != 0 ? 0xFF : 0x00) : (r & 0x11U);
    }
    const std::uint32_t id = ext ? static_cast<std::uint32_t>(rng() & kExtendedIdMask)
                                 : static_cast<std::uint32_t>(rng() & kStandardIdMask);
    const CanFrame f = classic(id, data, ext, rtr);
    const std::uint32_t exact = exact_bits(f).total();
    ASSERT_GE(exact, unstuffed_bits(f).total()) << "case " << k;
    ASSERT_LE(exact, worst_case_bits(f).total()) << "case " << k;
    const std::string s = stream_sof_to_crc(f);
    ASSERT_EQ(field(classic_frame_crc(f), 15), s.substr(s.size() - 15)) << "case " << k;
    const std::string stuffed = stuff_by_rescan(s);
    ASSERT_TRUE(destuffs_to(stuffed, s)) << "case " << k;
    ASSERT_EQ(exact, unstuffed_bits(f).total() + (stuffed.size() - s.size()))
        << "case " << k << " id 0x" << std::hex << id << " stream " << s;
  }
}

TEST(BusLoad, ByteTableStuffingEqualsTheBitwiseCount) {
  // classic_stuff_bits / classic_frame_crc go a byte at a time (the simulated bus calls them per
  // frame); the one-bit-per-byte primitives on the second encoder's stream are the reference.
  std::mt19937_64 rng(test::seed() + 17);
  for (std::uint64_t k = 0; k < 20 * test::count(); ++k) {
    const bool ext = (rng() & 1U) != 0;
    const bool rtr = rng() % 8 == 0;
    const auto n = static_cast<std::uint8_t>(rng() % 9);
    std::vector<std::uint8_t> data(n);
    const unsigned style = static_cast<unsigned>(rng() % 3);  // random, 00/FF-heavy, sparse
    for (auto& b : data) {
      const auto r = static_cast<std::uint8_t>(rng());
      b = style == 0 ? r : style == 1 ? ((r & 1U) != 0 ? 0xFF : 0x00) : (r & 0x11U);
    }
    const std::uint32_t id =
        static_cast<std::uint32_t>(rng() & (ext ? kExtendedIdMask : kStandardIdMask));
    CanFrame f = classic(id, data, ext, rtr);
    if (n == 8 && rng() % 2 == 0) f.len8_dlc = static_cast<std::uint8_t>(9 + rng() % 7);
    const std::string s = stream_sof_to_crc(f);
    const std::vector<std::uint8_t> bits = bits_of(s);
    ASSERT_EQ(classic_stuff_bits(f), stuff_bit_count(bits.data(), bits.size()))
        << "case " << k << " stream " << s;
    ASSERT_EQ(classic_frame_crc(f), can_crc15(bits.data(), bits.size() - 15)) << "case " << k;
  }
}

TEST(BusLoad, RawDlcAbove8IsOnTheWireButDataStaysAt8Bytes) {
  CanFrame f = classic(0x123, {1, 2, 3, 4, 5, 6, 7, 8});
  f.len8_dlc = 15;
  EXPECT_EQ(unstuffed_bits(f).total(), 47U + 64U);
  const std::string s = stream_sof_to_crc(f);
  EXPECT_EQ(s.substr(15, 4), "1111");
  EXPECT_EQ(exact_bits(f).total(), 47U + 64U + (stuff_by_rescan(s).size() - s.size()));
}

// ---- CAN FD ---------------------------------------------------------------------------------

TEST(BusLoad, FdWorstCaseFieldByField) {
  // 11-bit id, 8 bytes, BRS: stuffable SOF..data 22 + 64 = 86 bits -> 21 stuff bits, 3 of them
  // before BRS (after bits 5, 9, 13). Nominal: 17 + 3 + 12 = 32; data: ESI+DLC 5 + 64 + 18 +
  // CRC-17 field 28 = 115.
  FrameBits b = worst_case_bits(fd(0x181, 8, true));
  EXPECT_EQ(b.nominal, 32U);
  EXPECT_EQ(b.data, 115U);
  EXPECT_EQ(wire_time_ns(fd(0x181, 8, true), k1M5M), 32'000 + 23'000);
  // 64 bytes: 22 + 512 = 534 -> 133 stuff bits; CRC-21 field 33: data 5 + 512 + 130 + 33.
  b = worst_case_bits(fd(0x181, 64, true));
  EXPECT_EQ(b.nominal, 32U);
  EXPECT_EQ(b.data, 680U);
  EXPECT_EQ(wire_time_ns(fd(0x181, 64, true), k1M5M), 32'000 + 136'000);
  // 29-bit id, no data: arbitration 36 bits with 8 stuff bits; 41 -> 10 stuff bits in all.
  b = worst_case_bits(fd(0x1234567, 0, true, true));
  EXPECT_EQ(b.nominal, 36U + 8U + 12U);
  EXPECT_EQ(b.data, 5U + 2U + 28U);
  // CRC-17 up to 16 bytes, CRC-21 from 20 bytes.
  EXPECT_EQ(worst_case_bits(fd(0x181, 16, true)).data, 5U + 128U + (149U / 4U - 3U) + 28U);
  EXPECT_EQ(worst_case_bits(fd(0x181, 20, true)).data, 5U + 160U + (181U / 4U - 3U) + 33U);
}

TEST(BusLoad, FdWithoutBrsSendsTheSameBitsAtTheNominalRate) {
  for (std::size_t len : {0U, 1U, 8U, 12U, 16U, 20U, 32U, 48U, 64U}) {
    const FrameBits brs = worst_case_bits(fd(0x100, len, true));
    const FrameBits plain = worst_case_bits(fd(0x100, len, false));
    EXPECT_EQ(plain.data, 0U);
    EXPECT_EQ(plain.nominal, brs.total()) << "len " << len;
    EXPECT_EQ(wire_time_ns(fd(0x100, len, false), k1M5M),
              static_cast<std::int64_t>(plain.nominal) * 1000);
    // Unstuffed: the same fields without dynamic stuff bits.
    const std::uint32_t l = 22 + 8 * static_cast<std::uint32_t>(len);
    EXPECT_EQ(brs.total() - unstuffed_bits(fd(0x100, len, true)).total(), (l - 1) / 4);
    // FD exact falls back to the worst case.
    EXPECT_EQ(exact_bits(fd(0x100, len, true)).total(), brs.total());
  }
}

TEST(BusLoad, FdLengthIsPaddedToTheNextValidLength) {
  EXPECT_EQ(worst_case_bits(fd(0x100, 10, true)).total(),
            worst_case_bits(fd(0x100, 12, true)).total());
}

TEST(BusLoad, BitsToNsRoundsAndFallsBackToNominal) {
  EXPECT_EQ(bits_to_ns({3, 0}, BusTiming{800'000, 0}), 3750);
  EXPECT_EQ(bits_to_ns({1, 0}, BusTiming{333'333, 0}), 3000);
  EXPECT_EQ(bits_to_ns({10, 10}, BusTiming{1'000'000, 0}), 20'000);  // no data rate: nominal
  EXPECT_EQ(bits_to_ns({10, 10}, BusTiming{1'000'000, 2'000'000}), 15'000);
  EXPECT_EQ(bits_to_ns({10, 0}, BusTiming{0, 0}), 0);
  CanFrame e;
  e.flags = kError;
  EXPECT_EQ(worst_case_bits(e).total(), kErrorSequenceBits);
}

// ---- Cycle budgets (facts.md, "CAN bus capacity") -------------------------------------------

std::vector<CanFrame> joint_cycle(int joints, bool use_fd) {
  std::vector<CanFrame> v;
  for (int j = 1; j <= joints; ++j) {
    const auto node = static_cast<std::uint32_t>(j);
    if (use_fd) {
      v.push_back(fd(0x200 + node, 4, true));  // RPDO: torque
      v.push_back(fd(0x180 + node, 8, true));  // TPDO: position, status
    } else {
      v.push_back(classic(0x200 + node, {0, 0, 0, 0}));
      v.push_back(classic(0x180 + node, {0, 0, 0, 0, 0, 0, 0, 0}));
    }
  }
  v.push_back(classic(0x080, {}));  // SYNC
  return v;
}

TEST(BusLoad, SixJointsAt1kHzDoNotFitOnOneClassicBus) {
  const CycleLoad l = cycle_load(joint_cycle(6, false), k1M, 1'000'000);
  EXPECT_DOUBLE_EQ(l.busy_ns, 1'435'000.0);
  EXPECT_DOUBLE_EQ(l.period_ns, 1'000'000.0);
  EXPECT_DOUBLE_EQ(l.fraction, 1.435);
  EXPECT_TRUE(l.over());
  EXPECT_TRUE(l.over(1.0));
}

TEST(BusLoad, ThreeJointsFitAt74Point5Percent) {
  const CycleLoad l = cycle_load(joint_cycle(3, false), k1M, 1'000'000);
  EXPECT_DOUBLE_EQ(l.busy_ns, 745'000.0);
  EXPECT_NEAR(l.fraction, 0.745, 1e-12);
  EXPECT_FALSE(l.over());
  EXPECT_TRUE(l.over(0.7));
}

TEST(BusLoad, SixJointsFitOnCanFdWith5MbitData) {
  // Per joint 47 us (4-byte RPDO) + 55 us (8-byte TPDO), SYNC classic 55 us: 667 us.
  const CycleLoad l = cycle_load(joint_cycle(6, true), k1M5M, 1'000'000);
  EXPECT_DOUBLE_EQ(l.busy_ns, 667'000.0);
  EXPECT_FALSE(l.over());
}

TEST(BusLoad, ZeroPeriodIsAlwaysOver) {
  const CycleLoad l = cycle_load(joint_cycle(1, false), k1M, 0);
  EXPECT_TRUE(std::isinf(l.fraction));
  EXPECT_TRUE(l.over());
  const CycleLoad empty = cycle_load({}, k1M, 1'000'000);
  EXPECT_EQ(empty.fraction, 0.0);
  EXPECT_FALSE(empty.over(0.0));
}

TEST(BusLoad, DescribeSaysHowMuchAndWhetherOver) {
  const std::string s = describe(cycle_load(joint_cycle(6, false), k1M, 1'000'000), "can0");
  EXPECT_EQ(s, "can0: 1435.0 us of 1000.0 us per cycle (143.5 %), over the 80.0 % limit");
  const std::string t = describe(cycle_load(joint_cycle(3, false), k1M, 1'000'000), "can1");
  EXPECT_NE(t.find("within"), std::string::npos) << t;
}

}  // namespace
}  // namespace ilcan::drivers
