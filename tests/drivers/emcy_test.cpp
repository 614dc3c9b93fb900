// EMCY frames: decoding against hand-worked bytes, lengths, the id range, code texts (specific
// and by class) and the one-line description.
#include "ilcan/drivers/emcy.hpp"

#include <gtest/gtest.h>

#include <random>

#include "canopen_test_support.hpp"
#include "test_options.hpp"

namespace ilcan::drivers::canopen {
namespace {

using test_support::frame;
using test_support::text;

static_assert(noexcept(decode_emcy(CanFrame{}, std::declval<Emcy&>())));
static_assert(noexcept(encode_emcy(Emcy{})));
static_assert(noexcept(emcy_code_text(0)));

TEST(Emcy, DecodesHandWorkedFrame) {
  Emcy e;
  ASSERT_EQ(decode_emcy(frame("083#1023030102030405"), e), EmcyStatus::kOk);
  EXPECT_EQ(e.node, 3);
  EXPECT_EQ(e.code, 0x2310);
  EXPECT_EQ(e.error_register, 0x03);
  EXPECT_EQ(e.vendor, (std::array<std::uint8_t, 5>{1, 2, 3, 4, 5}));
  EXPECT_FALSE(e.is_reset());
  EXPECT_EQ(describe_emcy(e),
            "node 3: EMCY 0x2310 over-current (continuous, device output side), error register "
            "0x03 (generic, current), vendor 01 02 03 04 05");
}

TEST(Emcy, ErrorResetMessage) {
  Emcy e;
  ASSERT_EQ(decode_emcy(frame("0FF#0000000000000000"), e), EmcyStatus::kOk);
  EXPECT_EQ(e.node, 127);
  EXPECT_TRUE(e.is_reset());
  EXPECT_EQ(describe_emcy(e),
            "node 127: EMCY 0x0000 error reset or no error, error register 0x00 (none)");
}

TEST(Emcy, EncodeIsTheInverse) {
  const Emcy e{20, kEmcyHeartbeat, kErrRegCommunication | kErrRegGeneric, {0, 0, 0, 0, 9}};
  EXPECT_EQ(text(encode_emcy(e)), "094#3081110000000009");
  Emcy back;
  ASSERT_EQ(decode_emcy(encode_emcy(e), back), EmcyStatus::kOk);
  EXPECT_EQ(back, e);
}

TEST(Emcy, LengthsAndIds) {
  Emcy e{1, 0x1234, 5, {9, 9, 9, 9, 9}};
  const Emcy before = e;
  EXPECT_EQ(decode_emcy(frame("080#"), e), EmcyStatus::kNotEmcy) << "0x080 is SYNC";
  EXPECT_EQ(decode_emcy(frame("080#10230300"), e), EmcyStatus::kNotEmcy);
  EXPECT_EQ(decode_emcy(frame("100#1023030102030405"), e), EmcyStatus::kNotEmcy);
  EXPECT_EQ(decode_emcy(frame("183#1023030102030405"), e), EmcyStatus::kNotEmcy);
  EXPECT_EQ(decode_emcy(frame("083#1023"), e), EmcyStatus::kWrongLength);
  EXPECT_EQ(decode_emcy(frame("083#"), e), EmcyStatus::kWrongLength);
  CanFrame remote = frame("083#");
  remote.flags = kRemote;
  remote.len = 8;
  EXPECT_EQ(decode_emcy(remote, e), EmcyStatus::kNotEmcy);
  EXPECT_EQ(e, before) << "untouched";
  ASSERT_EQ(decode_emcy(frame("083#10811101"), e), EmcyStatus::kShort);
  EXPECT_EQ(e.code, kEmcyCanOverrun);
  EXPECT_EQ(e.error_register, 0x11);
  EXPECT_EQ(e.vendor, (std::array<std::uint8_t, 5>{1, 0, 0, 0, 0}));
}

TEST(Emcy, SpecificCodeTexts) {
  EXPECT_EQ(emcy_code_text(0x8110), "CAN overrun (objects lost)");
  EXPECT_EQ(emcy_code_text(0x8130), "life guard error or heartbeat error");
  EXPECT_EQ(emcy_code_text(0x8140), "recovered from bus-off");
  EXPECT_EQ(emcy_code_text(0x2310), "over-current (continuous, device output side)");
  EXPECT_EQ(emcy_code_text(0x3210), "over-voltage (DC link)");
  EXPECT_EQ(emcy_code_text(0x4310), "over-temperature (drive)");
  EXPECT_EQ(emcy_code_text(0x5530), "data storage: non-volatile data memory (EEPROM) error");
  EXPECT_EQ(emcy_code_text(0x8611), "following error");
  EXPECT_EQ(emcy_code_text(0xFF00), "device-specific (manufacturer) error");
  EXPECT_EQ(emcy_code_text(0x0000), "error reset or no error");
}

TEST(Emcy, UnknownCodesFallBackToTheirClass) {
  EXPECT_EQ(emcy_code_text(0x2311), "over-current (continuous, device output side)");
  EXPECT_EQ(emcy_code_text(0x2399), "current, device output side");
  EXPECT_EQ(emcy_code_text(0x2901), "current");
  EXPECT_EQ(emcy_code_text(0x3901), "voltage");
  EXPECT_EQ(emcy_code_text(0x8213), "PDO not processed due to length error");
  EXPECT_EQ(emcy_code_text(0x8A00), "monitoring");
  EXPECT_EQ(emcy_code_text(0xFF42), "device-specific (manufacturer) error");
  EXPECT_EQ(emcy_code_text(0x9123), "external error");
  EXPECT_EQ(emcy_code_text(0x0001), "unknown error code");
  EXPECT_EQ(emcy_code_text(0xA000), "unknown error code");
  EXPECT_EQ(emcy_code_text(0xE123), "unknown error code");
}

TEST(Emcy, ErrorRegisterText) {
  EXPECT_EQ(error_register_text(0), "none");
  EXPECT_EQ(error_register_text(0x01), "generic");
  EXPECT_EQ(error_register_text(0x89), "generic, temperature, manufacturer");
  EXPECT_EQ(error_register_text(0xFF),
            "generic, current, voltage, temperature, communication, device profile, reserved bit "
            "6, manufacturer");
}

TEST(Emcy, RandomFramesRoundTrip) {
  std::mt19937_64 rng(ilcan::test::seed());
  for (std::uint64_t k = 0; k < ilcan::test::count(); ++k) {
    Emcy e;
    e.node = static_cast<std::uint8_t>(1 + rng() % 127);
    e.code = static_cast<std::uint16_t>(rng());
    e.error_register = static_cast<std::uint8_t>(rng());
    for (auto& b : e.vendor) b = static_cast<std::uint8_t>(rng());
    Emcy back;
    ASSERT_EQ(decode_emcy(encode_emcy(e), back), EmcyStatus::kOk);
    ASSERT_EQ(back, e);
    ASSERT_FALSE(emcy_code_text(e.code).empty());
  }
}

}  // namespace
}  // namespace ilcan::drivers::canopen
