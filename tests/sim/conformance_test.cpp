// CiA 301 / 402 rules the strict drive emulator enforces, each one a test that failed on the
// lenient emulator before issue 16 (named below), and the vendor quirks the master must handle:
//   - a valid PDO's COB-ID keeps bits 0..29, also in the write that sets bit 31 (0x06090030);
//   - the register byte of every EMCY equals 0x1001 read right after it;
//   - one EMCY per error event (an active error raised again sends nothing);
//   - an error that clears sends the error-reset EMCY 0x0000 (heartbeat back, RPDO length
//     right again, warning cleared, main voltage back), with the remaining errors in 0x1001;
//   - quirks: a maximum number of mapped objects (0x06040042), absent optional objects
//     (0x06020000), a slow 0x6061 (seconds), booting in fault.
// The mapping procedure (count 0 first, only while invalid: 0x08000022; 64 bits: 0x06040042;
// not mappable: 0x06040041) and the value/length aborts are in pdo_test.cpp and
// sdo_server_test.cpp; they held before issue 16 already.
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "drive_bench.hpp"

namespace ilcan::sim::test {
namespace {

using Frames = std::vector<std::string>;

//! 0x1001 as the SDO upload answers it.
std::string reg_answer(std::uint8_t reg) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "583#4F011000%02X000000", reg);
  return buf;
}
constexpr const char* kReadReg = "603#4001100000000000";

TEST(StrictPdo, CobIdOfAValidPdoKeepsItsIdInTheWriteThatInvalidatesIt) {
  DriveBench b;
  // TPDO1 valid at 0x183: "invalid + 0x190" in one write is refused (lenient before: accepted).
  EXPECT_EQ(b.rig.request("603#2300180190010080"), "583#8000180130000906");
  EXPECT_EQ(b.rig.request("603#4000180100000000"), "583#4300180183010000") << "unchanged";
  // The CiA 301 way: invalid with the same id, then any id.
  EXPECT_EQ(b.rig.request("603#2300180183010080"), "583#6000180100000000");
  EXPECT_EQ(b.rig.request("603#2300180190010080"), "583#6000180100000000");
  EXPECT_EQ(b.rig.request("603#2300180190010000"), "583#6000180100000000");
  // Valid again at 0x190: invalidating it with another id is refused again.
  EXPECT_EQ(b.rig.request("603#2300180183010080"), "583#8000180130000906");
}

TEST(StrictPdo, MaximumNumberOfMappedObjectsIsAVendorLimit) {
  DriveConfig c = node3();
  c.max_mapped_objects = 2;
  c.default_pdo_mapping = false;  // the default TPDO1 has 3 entries
  DriveBench b(c);
  b.rig.command({"603#23001A0110004160", "603#23001A0220006460", "603#23001A0310007760"});
  EXPECT_EQ(b.rig.request("603#2F001A0003000000"), "583#80001A0042000406") << "3 > 2: 0x06040042";
  EXPECT_EQ(b.rig.request("603#2F001A0002000000"), "583#60001A0000000000");
  // The default mapping is checked against the limit at configure time.
  DriveConfig d = node3();
  d.max_mapped_objects = 2;
  Rig rig;
  EXPECT_THROW(DriveEmulator(rig.port(), d), std::invalid_argument);
}

TEST(StrictEmcy, RegisterByteEqualsObject1001AndOneEmcyPerError) {
  DriveBench b;
  b.start();
  b.drive.raise_emcy(0x8611);  // following error: generic + profile = 0x21
  b.rig.run_for(2 * kMs);
  EXPECT_EQ(b.rig.take(), Frames{"083#1186210000000000"});
  EXPECT_EQ(b.rig.request(kReadReg), reg_answer(0x21)) << "0x1001 = the EMCY's register";
  b.drive.raise_emcy(0x8611);
  b.rig.run_for(2 * kMs);
  EXPECT_TRUE(b.rig.take().empty()) << "the same error again is not a new event";
  b.drive.raise_emcy(0x2310);  // a second error: the register holds both
  b.rig.run_for(2 * kMs);
  EXPECT_EQ(b.rig.take(), Frames{"083#1023230000000000"});
  EXPECT_EQ(b.rig.request(kReadReg), reg_answer(0x23));
  b.drive.clear_emcy(0x8611);  // error reset, the over-current remains
  b.rig.run_for(2 * kMs);
  EXPECT_EQ(b.rig.take(), Frames{"083#0000030000000000"});
  EXPECT_EQ(b.rig.request(kReadReg), reg_answer(0x03));
  b.drive.clear_emcy(0x2310);
  b.rig.run_for(2 * kMs);
  EXPECT_EQ(b.rig.take(), Frames{"083#0000000000000000"});
  b.drive.clear_emcy(0x2310);
  b.rig.run_for(2 * kMs);
  EXPECT_TRUE(b.rig.take().empty()) << "nothing to clear";
  EXPECT_EQ(b.rig.request(kReadReg), reg_answer(0));
}

TEST(StrictEmcy, FaultRegisterStaysUntilTheFaultReset) {
  DriveBench b;
  b.drive.inject_fault(0x2310);
  b.rig.run_for(5 * kMs);
  EXPECT_EQ(b.rig.take(), Frames{"083#1023030000000000"});
  EXPECT_EQ(b.rig.request(kReadReg), reg_answer(0x03));
  b.rig.command({"000#8203"});  // reset communication keeps the application's fault
  EXPECT_EQ(b.drive.state(), DriveState::kFault);
  EXPECT_EQ(b.rig.request(kReadReg), reg_answer(0x03)) << "0x1001 shows the fault after it";
  b.cw(0x80);
  EXPECT_EQ(b.drive.state(), DriveState::kSwitchOnDisabled);
  EXPECT_EQ(b.rig.request(kReadReg), reg_answer(0));
}

TEST(StrictEmcy, HeartbeatBackSendsTheErrorReset) {
  DriveBench b;
  b.rig.command({"603#2316100164000100"});  // consumer: node 1, 100 ms
  b.rig.send("701#05");
  b.rig.run_for(150 * kMs);
  EXPECT_EQ(b.rig.take(), Frames{"083#3081110000000000"}) << "switch on disabled: a warning";
  EXPECT_EQ(b.rig.request(kReadReg), reg_answer(0x11));
  b.rig.send("701#05");  // the master is back
  b.rig.run_for(2 * kMs);
  EXPECT_EQ(b.rig.take(), Frames{"083#0000000000000000"});
  EXPECT_EQ(b.rig.request(kReadReg), reg_answer(0));
}

TEST(StrictEmcy, LatchedHeartbeatFaultWaitsForTheFaultReset) {
  DriveBench b;
  b.rig.command({"603#2316100164000100"});
  b.cw(0x06);  // ready to switch on: 0x6007 = 1 faults
  b.rig.send("701#05");
  b.rig.run_for(150 * kMs);
  EXPECT_EQ(b.rig.take(), Frames{"083#3081110000000000"});
  b.rig.send("701#05");
  b.rig.run_for(2 * kMs);
  EXPECT_TRUE(b.rig.take().empty()) << "the fault is latched";
  EXPECT_EQ(b.rig.request(kReadReg), reg_answer(0x11));
  b.cw(0x80);
  EXPECT_EQ(b.rig.request(kReadReg), reg_answer(0));
}

TEST(StrictEmcy, RpdoLengthErrorEndsWithTheErrorReset) {
  DriveBench b;
  b.start();
  b.rig.send("203#06");
  b.rig.run_for(2 * kMs);
  EXPECT_EQ(b.rig.take(), Frames{"083#1082110000000000"});
  EXPECT_EQ(b.rig.request(kReadReg), reg_answer(0x11));
  b.rig.send("203#06000000");
  b.rig.run_for(2 * kMs);
  EXPECT_EQ(b.rig.take(), Frames{"083#0000000000000000"});
  EXPECT_EQ(b.rig.request(kReadReg), reg_answer(0));
}

TEST(StrictEmcy, MainVoltageBackClearsOnlyTheUnderVoltage) {
  DriveBench b;
  b.drive.set_main_voltage(false);
  b.rig.run_for(2 * kMs);
  EXPECT_EQ(b.rig.take(), Frames{"083#2032050000000000"});
  EXPECT_EQ(b.rig.request(kReadReg), reg_answer(0x05));
  b.drive.inject_fault(0x2310);
  b.rig.run_for(5 * kMs);
  EXPECT_EQ(b.rig.take(), Frames{"083#1023070000000000"});
  b.drive.set_main_voltage(true);
  b.rig.run_for(2 * kMs);
  EXPECT_EQ(b.rig.take(), Frames{"083#0000030000000000"}) << "the fault's bits remain";
}

TEST(StrictSdo, UserLabelTakesASegmentedDownload) {
  DriveBench b;
  EXPECT_EQ(b.rig.request("603#2100200005000000"), "583#6000200000000000");  // 5 bytes coming
  EXPECT_EQ(b.rig.request("603#056C6162656C0000"), "583#2000000000000000");  // "label", last
  EXPECT_EQ(b.rig.request("603#4000200000000000"), "583#4100200005000000");  // segmented up
  EXPECT_EQ(b.rig.request("603#6000000000000000"), "583#056C6162656C0000");
  EXPECT_EQ(b.rig.request("603#2100200021000000"), "583#8000200012000706") << "33 > 32 bytes";
}

TEST(DriveQuirks, AbsentOptionalObjects) {
  DriveConfig c = node3();
  c.absent_objects = {0x60C2, 0x6065, 0x6087, 0x6007};
  DriveBench b(c);
  EXPECT_EQ(b.rig.request("603#40C2600100000000"), "583#80C2600100000206");
  EXPECT_EQ(b.rig.request("603#2365600010270000"), "583#8065600000000206");
  EXPECT_EQ(b.rig.request("603#4087600000000000"), "583#8087600000000206");
  EXPECT_EQ(b.rig.request("603#4072600000000000"), "583#4B726000B80B0000") << "0x6072 is there";
  DriveConfig bad = node3();
  bad.absent_objects = {0x6041};
  Rig rig;
  EXPECT_THROW(DriveEmulator(rig.port(), bad), std::invalid_argument) << "not optional";
}

TEST(DriveQuirks, SlowModeChange) {
  DriveConfig c = node3();
  c.mode_change_ns = 2'000'000'000;  // 2 s
  DriveBench b(c);
  EXPECT_EQ(b.rig.request("603#2F6060000A000000"), "583#6060600000000000");
  EXPECT_EQ(b.rig.request("603#4061600000000000"), "583#4F61600000000000") << "still 0";
  b.rig.run_for(1'900 * kMs);
  EXPECT_EQ(b.drive.mode_display(), 0);
  b.rig.run_for(200 * kMs);
  EXPECT_EQ(b.rig.request("603#4061600000000000"), "583#4F6160000A000000") << "after 2 s";
  EXPECT_EQ(b.drive.mode(), 10);
}

TEST(DriveQuirks, BootsInFaultAndNeedsAFaultReset) {
  DriveBench b(node3(), nullptr, false);
  b.drive.set_boot_fault(0x5000);
  b.rig.run_to(1 * kMs);  // power-on: boots in fault
  const Frames heard = b.rig.take();
  ASSERT_EQ(heard.size(), 2U);
  EXPECT_EQ(heard[0], "703#00");
  EXPECT_EQ(heard[1], "083#0050010000000000");
  EXPECT_EQ(b.drive.state(), DriveState::kFault);
  EXPECT_EQ(b.rig.request(kReadReg), reg_answer(0x01));
  b.cw(0x80);
  EXPECT_EQ(b.drive.state(), DriveState::kSwitchOnDisabled);
}

}  // namespace
}  // namespace ilcan::sim::test
