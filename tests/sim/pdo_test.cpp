// PDOs of the emulated drive: default mapping, TPDO after SYNC with exact bytes, RPDO applied
// at the next SYNC, the CiA 301 remapping procedure and its aborts, COB-IDs, transmission types,
// length errors, the wrong-length fault hook.
#include "ilcan/sim/pdo.hpp"

#include <gtest/gtest.h>

#include <numbers>
#include <string>
#include <vector>

#include "drive_bench.hpp"

namespace ilcan::sim::test {
namespace {

using Frames = std::vector<std::string>;

//! SYNC, 2 ms, what was heard.
Frames sync(DriveBench& b) {
  b.rig.send("080#");
  b.rig.run_for(2 * kMs);
  return b.rig.take();
}

TEST(Pdo, DefaultMappingIsReadable) {
  DriveBench b;
  EXPECT_EQ(b.rig.request("603#40001A0000000000"), "583#4F001A0003000000");
  EXPECT_EQ(b.rig.request("603#40001A0100000000"), "583#43001A0110004160");  // 0x60410010
  EXPECT_EQ(b.rig.request("603#40001A0200000000"), "583#43001A0220006460");  // 0x60640020
  EXPECT_EQ(b.rig.request("603#40001A0300000000"), "583#43001A0310007760");  // 0x60770010
  EXPECT_EQ(b.rig.request("603#4000180100000000"), "583#4300180183010000");  // 0x183
  EXPECT_EQ(b.rig.request("603#4000180200000000"), "583#4F00180201000000");  // every SYNC
  EXPECT_EQ(b.rig.request("603#4000180000000000"), "583#4F00180005000000");
  EXPECT_EQ(b.rig.request("603#4000180400000000"), "583#8000180411000906");  // sub 4 reserved
  EXPECT_EQ(b.rig.request("603#4001180100000000"), "583#4301180183020080");  // TPDO2 off
  EXPECT_EQ(b.rig.request("603#40011A0100000000"), "583#43011A0120006C60");  // 0x606C0020
  EXPECT_EQ(b.rig.request("603#4000140100000000"), "583#4300140103020000");  // 0x203
  EXPECT_EQ(b.rig.request("603#4000160000000000"), "583#4F00160002000000");
  EXPECT_EQ(b.rig.request("603#4000160200000000"), "583#4300160210007160");  // 0x60710010
  EXPECT_EQ(b.rig.request("603#4001140100000000"), "583#4301140103030080");  // RPDO2 off
}

TEST(Pdo, Tpdo1AfterEachSyncWithExactBytes) {
  FirstOrderMotor m({1e-4, 1e-3, std::numbers::pi, 0.0});  // half a turn: 65536 counts
  DriveBench b(node3(), &m);
  b.start();
  EXPECT_EQ(sync(b), Frames{"183#5002000001000000"});
  m.set_state(-std::numbers::pi / 2, 0.0);  // -32768 = 0xFFFF8000
  EXPECT_EQ(sync(b), Frames{"183#50020080FFFF0000"});
  b.rig.send("080#01");  // a SYNC with a counter is a SYNC
  b.rig.run_for(2 * kMs);
  EXPECT_EQ(b.rig.take(), Frames{"183#50020080FFFF0000"});
  b.rig.send("080#0102");  // two bytes: not a SYNC
  b.rig.run_for(2 * kMs);
  EXPECT_TRUE(b.rig.take().empty());
  EXPECT_EQ(b.drive.device().stats().tpdos_sent, 3U);
}

TEST(Pdo, RpdoIsAppliedAtTheNextSync) {
  DriveBench b;
  b.start();
  b.rig.send("203#06000000");  // shutdown
  b.rig.run_for(2 * kMs);
  EXPECT_EQ(b.drive.state(), DriveState::kSwitchOnDisabled) << "not before the SYNC";
  // The TPDO samples the state at the SYNC, before the RPDO is applied.
  EXPECT_EQ(sync(b), Frames{"183#5002000000000000"});
  EXPECT_EQ(b.drive.state(), DriveState::kReadyToSwitchOn);
  EXPECT_EQ(sync(b), Frames{"183#3102000000000000"});
  // The latest RPDO before a SYNC wins.
  b.rig.send("203#00000000");
  b.rig.send("203#07000000");
  b.rig.run_for(2 * kMs);
  EXPECT_EQ(sync(b), Frames{"183#3102000000000000"});
  EXPECT_EQ(b.drive.state(), DriveState::kSwitchedOn);
  EXPECT_EQ(sync(b), Frames{"183#3302000000000000"});
  EXPECT_EQ(b.drive.device().stats().rpdos_applied, 2U);
}

TEST(Pdo, RpdoTargetTorqueDrivesTheMotorFromTheSync) {
  DriveConfig c = node3();
  c.initial_mode = 10;
  DriveBench b(c);
  b.start();
  for (const char* cw : {"203#06000000", "203#07000000", "203#0F000000"}) {
    b.rig.send(cw);
    sync(b);
  }
  ASSERT_EQ(b.drive.state(), DriveState::kOperationEnabled);
  EXPECT_EQ(sync(b), Frames{"183#3712000000000000"});  // 0x1237: enabled, CST, no torque
  b.rig.send("203#0F006400");                          // 10 % of 1 Nm
  b.rig.run_for(2 * kMs);
  EXPECT_EQ(b.drive.torque_Nm(), 0.0);
  b.rig.send("080#");
  b.rig.run_for(1 * kUs);
  EXPECT_EQ(b.drive.torque_Nm(), 0.0) << "the SYNC is still on the wire";
  b.rig.run_for(2 * kMs);
  EXPECT_DOUBLE_EQ(b.drive.torque_Nm(), 0.1);
  EXPECT_EQ(b.rig.take(), Frames{"183#3712000000000000"}) << "sampled before the RPDO acted";
  const auto f = frame(sync(b).at(0));
  EXPECT_EQ(f.data[0] | (f.data[1] << 8), 0x1237);
  EXPECT_EQ(f.data[6] | (f.data[7] << 8), 100) << "torque actual [0.1 %]";
  const std::int32_t pos = static_cast<std::int32_t>(
      std::uint32_t{f.data[2]} | (std::uint32_t{f.data[3]} << 8) |
      (std::uint32_t{f.data[4]} << 16) | (std::uint32_t{f.data[5]} << 24));
  EXPECT_GT(pos, 0) << "the motor turned";
  EXPECT_LT(pos, b.drive.position_counts()) << "sampled at the SYNC; the motor kept going";
}

TEST(Pdo, RemappingProcedure) {
  FirstOrderMotor m({1e-4, 0.0, 0.0, 2.0 * std::numbers::pi});  // 1 rev/s, undamped
  DriveBench b(node3(), &m);
  EXPECT_EQ(b.rig.request("603#2300180183010080"), "583#6000180100000000");  // 1. not valid
  EXPECT_EQ(b.rig.request("603#2F001A0000000000"), "583#60001A0000000000");  // 2. count 0
  EXPECT_EQ(b.rig.request("603#23001A0120006C60"), "583#60001A0100000000");  // 3. velocity
  EXPECT_EQ(b.rig.request("603#23001A0210004160"), "583#60001A0200000000");  //    statusword
  EXPECT_EQ(b.rig.request("603#2F001A0002000000"), "583#60001A0000000000");  // 4. count 2
  EXPECT_EQ(b.rig.request("603#2300180183010000"), "583#6000180100000000");  // 5. valid
  b.start();
  EXPECT_EQ(sync(b), Frames{"183#000002005002"});  // 131072 counts/s, 0x0250
  // Count 1: the velocity alone.
  EXPECT_EQ(b.rig.request("603#2300180183010080"), "583#6000180100000000");
  EXPECT_EQ(b.rig.request("603#2F001A0000000000"), "583#60001A0000000000");
  EXPECT_EQ(b.rig.request("603#2F001A0001000000"), "583#60001A0000000000");
  EXPECT_EQ(b.rig.request("603#2300180183010000"), "583#6000180100000000");
  EXPECT_EQ(sync(b), Frames{"183#00000200"});
}

TEST(Pdo, RemappingAborts) {
  DriveBench b;
  // Mapping of a valid PDO: device state.
  EXPECT_EQ(b.rig.request("603#2F001A0000000000"), "583#80001A0022000008");
  EXPECT_EQ(b.rig.request("603#23001A0120006C60"), "583#80001A0122000008");
  EXPECT_EQ(b.rig.request("603#2300180183010080"), "583#6000180100000000");
  // Entries while the count is not 0: device state.
  EXPECT_EQ(b.rig.request("603#23001A0120006C60"), "583#80001A0122000008");
  // Count 4 with entry 4 never written: no object.
  EXPECT_EQ(b.rig.request("603#2F001A0004000000"), "583#80001A0000000206");
  EXPECT_EQ(b.rig.request("603#2F001A0009000000"), "583#80001A0031000906");  // > 8
  EXPECT_EQ(b.rig.request("603#2F001A0000000000"), "583#60001A0000000000");
  EXPECT_EQ(b.rig.request("603#23001A0110000050"), "583#80001A0100000206");  // 0x5000: none
  EXPECT_EQ(b.rig.request("603#23001A0120006560"), "583#80001A0141000406");  // 0x6065: no map
  EXPECT_EQ(b.rig.request("603#23001A0120004160"), "583#80001A0141000406");  // 32 bits of U16
  EXPECT_EQ(b.rig.request("603#23001A0108004160"), "583#80001A0141000406");  // 8 bits of U16
  EXPECT_EQ(b.rig.request("603#23001A0110000600"), "583#80001A0141000406");  // dummy in TPDO
  EXPECT_EQ(b.rig.request("603#23001A0141004160"), "583#80001A0142000406");  // 65 bits
  EXPECT_EQ(b.rig.request("603#23001A0100000810"), "583#80001A0141000406");  // string 0x1008
  // Three 32-bit entries do not fit.
  EXPECT_EQ(b.rig.request("603#23001A0120006460"), "583#60001A0100000000");
  EXPECT_EQ(b.rig.request("603#23001A0220006460"), "583#60001A0200000000");
  EXPECT_EQ(b.rig.request("603#23001A0320006460"), "583#60001A0300000000");
  EXPECT_EQ(b.rig.request("603#2F001A0003000000"), "583#80001A0042000406");
  EXPECT_EQ(b.rig.request("603#2F001A0002000000"), "583#60001A0000000000");
  // RPDO: read-only objects are not mappable into it.
  EXPECT_EQ(b.rig.request("603#2300140103020080"), "583#6000140100000000");
  EXPECT_EQ(b.rig.request("603#2F00160000000000"), "583#6000160000000000");
  EXPECT_EQ(b.rig.request("603#2300160110004160"), "583#8000160141000406");
  EXPECT_EQ(b.rig.request("603#2300160110000600"), "583#6000160100000000");  // dummy U16 ok
  EXPECT_EQ(b.rig.request("603#2300160220000600"), "583#8000160241000406");  // dummy U16, 32 bits
}

TEST(Pdo, DummyEntryInAnRpdoSkipsBytes) {
  DriveBench b;
  b.rig.command({"603#2300140103020080", "603#2F00160000000000", "603#2300160110000600",
                 "603#2300160210007160", "603#2F00160002000000", "603#2300140103020000"});
  b.start();
  b.rig.send("203#FFFF6400");
  sync(b);
  EXPECT_EQ(b.drive.od().get(b.drive.od().find(0x6071, 0)), 100);
  EXPECT_EQ(b.drive.controlword(), 0) << "the dummy bytes went nowhere";
}

TEST(Pdo, CobIdRules) {
  DriveBench b;
  EXPECT_EQ(b.rig.request("603#2300180190010000"), "583#8000180130000906");  // new id, valid
  EXPECT_EQ(b.rig.request("603#2300180183010020"), "583#8000180130000906");  // 29-bit
  EXPECT_EQ(b.rig.request("603#2300180183010000"), "583#6000180100000000");  // same: fine
  EXPECT_EQ(b.rig.request("603#2300180183010080"), "583#6000180100000000");
  EXPECT_EQ(b.rig.request("603#2300180103060000"), "583#8000180130000906");  // 0x603 restricted
  EXPECT_EQ(b.rig.request("603#2300180103070000"), "583#8000180130000906");  // 0x703 restricted
  EXPECT_EQ(b.rig.request("603#2300180100080000"), "583#8000180130000906");  // bit 11 set
  EXPECT_EQ(b.rig.request("603#2300180190010000"), "583#6000180100000000");  // 0x190, valid
  b.start();
  EXPECT_EQ(sync(b), Frames{"190#5002000000000000"});
  // TPDO2 (velocity) on at its default id.
  EXPECT_EQ(b.rig.request("603#2301180183020000"), "583#6001180100000000");
  EXPECT_EQ(sync(b), (Frames{"190#5002000000000000", "283#00000000"}));
}

TEST(Pdo, TransmissionTypes) {
  DriveBench b;
  EXPECT_EQ(b.rig.request("603#2F001802F1000000"), "583#8000180230000906");  // reserved
  EXPECT_EQ(b.rig.request("603#2F001802FC000000"), "583#8000180230000906");  // RTR only
  EXPECT_EQ(b.rig.request("603#2F00180202000000"), "583#6000180200000000");  // every 2nd
  b.start();
  int n = 0;
  for (int i = 0; i < 6; ++i) n += static_cast<int>(sync(b).size());
  EXPECT_EQ(n, 3);
  // Type 0: at a SYNC, when the data changed.
  EXPECT_EQ(b.rig.request("603#2F00180200000000"), "583#6000180200000000");
  EXPECT_EQ(sync(b).size(), 1U);
  EXPECT_EQ(sync(b).size(), 0U);
  b.cw(0x06);
  EXPECT_EQ(sync(b), Frames{"183#3102000000000000"});
  EXPECT_EQ(sync(b).size(), 0U);
  // Type 255 with a 10 ms event timer: without any SYNC.
  EXPECT_EQ(b.rig.request("603#2B0018050A000000"), "583#6000180500000000");
  EXPECT_EQ(b.rig.request("603#2F001802FF000000"), "583#6000180200000000");
  b.rig.run_for(100 * kMs);
  const auto heard = b.rig.take_heard();
  ASSERT_GE(heard.size(), 10U);
  for (std::size_t i = 1; i < heard.size(); ++i) {
    EXPECT_EQ(heard[i].text, "183#3102000000000000");
    EXPECT_EQ(heard[i].t_ns - heard[i - 1].t_ns, 10 * kMs);
  }
  EXPECT_EQ(sync(b).size(), 0U) << "an event-driven TPDO ignores SYNC";
  EXPECT_TRUE(b.drive.device().request_tpdo(1));
  EXPECT_FALSE(b.drive.device().request_tpdo(2)) << "TPDO2 is not valid";
}

TEST(Pdo, RpdoLengthErrorsRaiseEmcyOnce) {
  DriveBench b;
  b.start();
  b.rig.send("203#06");
  b.rig.run_for(2 * kMs);
  EXPECT_EQ(b.rig.take(), Frames{"083#1082110000000000"});  // 0x8210
  b.rig.send("203#06");
  b.rig.run_for(2 * kMs);
  EXPECT_TRUE(b.rig.take().empty()) << "once";
  sync(b);
  EXPECT_EQ(b.drive.state(), DriveState::kSwitchOnDisabled) << "too short: not processed";
  b.rig.send("203#06000000");
  sync(b);
  EXPECT_EQ(b.drive.state(), DriveState::kReadyToSwitchOn);
  b.rig.send("203#0700000000");  // too long: used, reported
  b.rig.run_for(2 * kMs);
  EXPECT_EQ(b.rig.take(), Frames{"083#2082110000000000"});  // 0x8220
  sync(b);
  EXPECT_EQ(b.drive.state(), DriveState::kSwitchedOn);
  EXPECT_EQ(b.drive.device().stats().rpdo_length_errors, 3U);
}

TEST(Pdo, WrongLengthTpdoFault) {
  DriveBench b;
  b.start();
  b.drive.comm_faults().tpdo_length[0] = 6;
  EXPECT_EQ(sync(b), Frames{"183#500200000000"});
  b.drive.comm_faults().tpdo_length[0] = 0;
  EXPECT_EQ(sync(b), Frames{"183#"});
  b.drive.comm_faults().tpdo_length[0] = -1;
  EXPECT_EQ(sync(b), Frames{"183#5002000000000000"});
}

TEST(Pdo, UnmappedDriveIsConfiguredByTheMaster) {
  DriveConfig c = node3();
  c.default_pdo_mapping = false;
  DriveBench b(c);
  EXPECT_EQ(b.rig.request("603#40001A0000000000"), "583#4F001A0000000000");
  EXPECT_EQ(b.rig.request("603#4000180100000000"), "583#4300180183010080");
  b.start();
  EXPECT_TRUE(sync(b).empty());
  b.rig.command({"000#8003"});
  for (const char* f : {"603#23001A0110004160", "603#23001A0220006460", "603#23001A0310007760",
                        "603#2F001A0003000000", "603#2300180183010000", "603#2300160110004060",
                        "603#2300160210007160", "603#2F00160002000000", "603#2300140103020000"}) {
    EXPECT_EQ(b.rig.request(f).substr(0, 6), "583#60") << f;
  }
  b.start();
  b.rig.send("203#06000000");
  EXPECT_EQ(sync(b), Frames{"183#5002000000000000"});
  EXPECT_EQ(sync(b), Frames{"183#3102000000000000"});
}

TEST(Pdo, TwoDrivesAnswerOneSyncInIdOrder) {
  Rig rig;
  DriveConfig c3 = node3();
  DriveConfig c4 = node3();
  c4.node_id = 4;
  DriveEmulator d4(rig.port(), c4);  // attached first: arbitration, not attach order, decides
  DriveEmulator d3(rig.port(), c3);
  rig.add(d4);
  rig.add(d3);
  rig.run_to(1 * kMs);
  EXPECT_EQ(rig.take(), (Frames{"703#00", "704#00"}));
  rig.command({"000#0100"});
  rig.send("080#");
  rig.run_for(2 * kMs);
  EXPECT_EQ(rig.take(), (Frames{"183#5002000000000000", "184#5002000000000000"}));
}

TEST(PdoRules, RestrictedIdsAndTransmissionTypes) {
  EXPECT_TRUE(restricted_can_id(0x000));
  EXPECT_TRUE(restricted_can_id(0x07F));
  EXPECT_TRUE(restricted_can_id(0x180));  // 0x101..0x180; TPDO1 of node 1 is 0x181
  EXPECT_FALSE(restricted_can_id(0x181));
  EXPECT_FALSE(restricted_can_id(0x580));
  EXPECT_TRUE(restricted_can_id(0x581));
  EXPECT_TRUE(restricted_can_id(0x67F));
  EXPECT_FALSE(restricted_can_id(0x680));
  EXPECT_TRUE(restricted_can_id(0x6E0));
  EXPECT_FALSE(restricted_can_id(0x700));
  EXPECT_TRUE(restricted_can_id(0x701));
  EXPECT_TRUE(restricted_can_id(0x7FF));
  for (int t = 0; t < 256; ++t)
    EXPECT_EQ(supported_transmission_type(static_cast<std::uint8_t>(t)),
              t <= 240 || t == 254 || t == 255)
        << t;
}

}  // namespace
}  // namespace ilcan::sim::test
