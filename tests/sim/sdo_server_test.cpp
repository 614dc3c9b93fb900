// SDO server of the emulated drive (node 3) over the simulated bus, with hand-built master
// frames: expedited and segmented upload and download, toggle, every abort, timeout, NMT gating.
#include <gtest/gtest.h>

#include <string>

#include "drive_bench.hpp"
#include "ilcan/drivers/canopen.hpp"

namespace ilcan::sim::test {
namespace {

using T = DataType;
using A = Access;

DriveConfig cst_node3() {
  DriveConfig c = node3();
  c.initial_mode = 10;
  return c;
}

//! A drive with two test objects: 0x2F00 a RW string (32 bytes), 0x2F01 a WO U32.
struct SdoBench : DriveBench {
  ObjectId label = drive.od().add(
      ObjectSpec(0x2F00, 0, T::kVisibleString, A::kReadWrite, "label").init_text("", 32));
  ObjectId key = drive.od().add(ObjectSpec(0x2F01, 0, T::kUnsigned32, A::kWriteOnly, "key"));
  SdoBench() : DriveBench(cst_node3(), nullptr, false) {
    rig.run_to(1 * kMs);
    rig.take();
  }
};

TEST(SdoServer, ExpeditedUploadOfEverySize) {
  SdoBench b;
  EXPECT_EQ(b.rig.request("603#4061600000000000"), "583#4F6160000A000000");  // 0x6061 = 10, I8
  EXPECT_EQ(b.rig.request("603#4041600000000000"), "583#4B41600050020000");  // statusword 0x0250
  EXPECT_EQ(b.rig.request("603#4000100000000000"), "583#4300100092010200");  // 0x00020192
  EXPECT_EQ(b.rig.request("603#4001100000000000"), "583#4F01100000000000");  // error register
  EXPECT_EQ(b.rig.request("603#4018100100000000"), "583#43181001C1040000");  // vendor id
  EXPECT_EQ(b.rig.request("603#4076600000000000"), "583#43766000E8030000");  // rated 1000 mNm
}

TEST(SdoServer, ExpeditedDownloadThenReadBack) {
  SdoBench b;
  EXPECT_EQ(b.rig.request("603#2B71600023010000"), "583#6071600000000000");
  EXPECT_EQ(b.rig.request("603#4071600000000000"), "583#4B71600023010000");
  // Size not indicated (0x22): the object's own size counts.
  EXPECT_EQ(b.rig.request("603#2271600034120000"), "583#6071600000000000");
  EXPECT_EQ(b.rig.request("603#4071600000000000"), "583#4B71600034120000");
  EXPECT_EQ(b.rig.request("603#2365600000100000"), "583#6065600000000000");  // U32
  EXPECT_EQ(b.rig.request("603#4065600000000000"), "583#4365600000100000");
}

TEST(SdoServer, SegmentedUploadOfTheDeviceName) {
  SdoBench b;  // "ilcan sim drive", 15 bytes
  EXPECT_EQ(b.rig.request("603#4008100000000000"), "583#410810000F000000");
  EXPECT_EQ(b.rig.request("603#6000000000000000"), "583#00696C63616E2073");  // "ilcan s"
  EXPECT_EQ(b.rig.request("603#7000000000000000"), "583#10696D2064726976");  // "im driv"
  EXPECT_EQ(b.rig.request("603#6000000000000000"), "583#0D65000000000000");  // "e", last
  // Done: another segment request is out of sequence.
  EXPECT_EQ(b.rig.request("603#7000000000000000"), "583#8000000001000405");
}

TEST(SdoServer, SegmentedDownloadOfAString) {
  SdoBench b;
  EXPECT_EQ(b.rig.request("603#21002F000C000000"), "583#60002F0000000000");  // 12 bytes
  EXPECT_EQ(b.rig.request("603#0068656C6C6F2077"), "583#2000000000000000");  // "hello w"
  EXPECT_EQ(b.rig.request("603#156F726C64210000"), "583#3000000000000000");  // "orld!", last
  EXPECT_EQ(b.drive.od().get_text(b.label), "hello world!");
  EXPECT_EQ(b.rig.request("603#40002F0000000000"), "583#41002F000C000000");
  EXPECT_EQ(b.rig.request("603#6000000000000000"), "583#0068656C6C6F2077");
  EXPECT_EQ(b.rig.request("603#7000000000000000"), "583#156F726C64210000");
}

TEST(SdoServer, SegmentedDownloadWithoutSizeAndIntoANumber) {
  SdoBench b;
  EXPECT_EQ(b.rig.request("603#20002F0000000000"), "583#60002F0000000000");  // size unknown
  EXPECT_EQ(b.rig.request("603#0761626364000000"), "583#2000000000000000");  // "abcd", last
  EXPECT_EQ(b.drive.od().get_text(b.label), "abcd");
  EXPECT_EQ(b.rig.request("603#2165600004000000"), "583#6065600000000000");  // U32, 4 bytes
  EXPECT_EQ(b.rig.request("603#0778563412000000"), "583#2000000000000000");
  EXPECT_EQ(b.rig.request("603#4065600000000000"), "583#4365600078563412");
}

TEST(SdoServer, EmptyStringUploadsSegmented) {
  SdoBench b;
  EXPECT_EQ(b.rig.request("603#40002F0000000000"), "583#41002F0000000000");
  EXPECT_EQ(b.rig.request("603#6000000000000000"), "583#0F00000000000000");  // 0 bytes, last
}

TEST(SdoServer, ToggleErrorsAbort) {
  SdoBench b;
  EXPECT_EQ(b.rig.request("603#21002F000C000000"), "583#60002F0000000000");
  EXPECT_EQ(b.rig.request("603#1068656C6C6F2077"), "583#80002F0000000305");  // t = 1 first
  EXPECT_EQ(b.rig.request("603#4008100000000000"), "583#410810000F000000");
  EXPECT_EQ(b.rig.request("603#6000000000000000"), "583#00696C63616E2073");
  EXPECT_EQ(b.rig.request("603#6000000000000000"), "583#8008100000000305");  // t = 0 again
}

TEST(SdoServer, StalledSegmentedTransferTimesOut) {
  SdoBench b;
  b.rig.send("603#21002F000C000000");
  const std::int64_t t0 = b.rig.net.now_ns();
  b.rig.run_for(1500 * kMs);
  const auto heard = b.rig.take_heard();
  ASSERT_EQ(heard.size(), 2U);
  EXPECT_EQ(heard[0].text, "583#60002F0000000000");
  EXPECT_EQ(heard[1].text, "583#80002F0000000405");
  // The abort goes out 1 s after the request arrived, like the answer did then (the two frames'
  // wire times differ by a few bit times of stuffing).
  EXPECT_NEAR(static_cast<double>(heard[1].t_ns - heard[0].t_ns), 1000.0 * kMs, 20.0 * kUs);
  EXPECT_LE(heard[1].t_ns - t0, 1001 * kMs);
  EXPECT_EQ(b.drive.device().sdo_stats().timeouts, 1U);
  // A segment after the abort is out of sequence.
  EXPECT_EQ(b.rig.request("603#0068656C6C6F2077"), "583#8000000001000405");
}

TEST(SdoServer, AbortCodes) {
  SdoBench b;
  // No object, no subindex.
  EXPECT_EQ(b.rig.request("603#4000500000000000"), "583#8000500000000206");
  EXPECT_EQ(b.rig.request("603#4018100500000000"), "583#8018100511000906");
  EXPECT_EQ(b.rig.request("603#2B18100500000000"), "583#8018100511000906");
  // Read-only, write-only.
  EXPECT_EQ(b.rig.request("603#2B41600006000000"), "583#8041600002000106");
  EXPECT_EQ(b.rig.request("603#2308100061626364"), "583#8008100002000106");  // const name
  EXPECT_EQ(b.rig.request("603#40012F0000000000"), "583#80012F0001000106");
  EXPECT_EQ(b.rig.request("603#23012F0078563412"), "583#60012F0000000000");  // WO writes fine
  // Value range: an unsupported mode, 0x605A outside 0..8.
  EXPECT_EQ(b.rig.request("603#2F60600008000000"), "583#8060600030000906");
  EXPECT_EQ(b.rig.request("603#2B5A600009000000"), "583#805A600031000906");
  EXPECT_EQ(b.rig.request("603#2B5A6000FFFF0000"), "583#805A600032000906");
  // Length mismatch: expedited and segmented.
  EXPECT_EQ(b.rig.request("603#2340600006000000"), "583#8040600012000706");
  EXPECT_EQ(b.rig.request("603#2F40600006000000"), "583#8040600013000706");
  EXPECT_EQ(b.rig.request("603#2140600003000000"), "583#8040600012000706");
  EXPECT_EQ(b.rig.request("603#2140600001000000"), "583#8040600013000706");
  EXPECT_EQ(b.rig.request("603#21002F0021000000"), "583#80002F0012000706");  // 33 > 32
  EXPECT_EQ(b.rig.request("603#21002F000C000000"), "583#60002F0000000000");
  EXPECT_EQ(b.rig.request("603#0168656C6C6F2077"), "583#80002F0010000706");  // 7 of 12, last
  // Unknown command specifier (block download), segment without a transfer.
  EXPECT_EQ(b.rig.request("603#C000100000000000"), "583#8000100001000405");
  EXPECT_EQ(b.rig.request("603#6000000000000000"), "583#8000000001000405");
  EXPECT_EQ(b.rig.request("603#0000000000000000"), "583#8000000001000405");
  // Nothing of it stuck: the values are unchanged.
  EXPECT_EQ(b.drive.mode(), 10);
  EXPECT_EQ(b.rig.request("603#405A600000000000"), "583#4B5A600002000000");
  EXPECT_EQ(b.drive.device().sdo_stats().aborts_sent, 18U);
}

TEST(SdoServer, ClientAbortEndsTheTransferSilently) {
  SdoBench b;
  EXPECT_EQ(b.rig.request("603#4008100000000000"), "583#410810000F000000");
  b.rig.send("603#8008100000000000");
  b.rig.run_for(2 * kMs);
  EXPECT_TRUE(b.rig.take().empty());
  EXPECT_EQ(b.rig.request("603#6000000000000000"), "583#8000000001000405");
  EXPECT_EQ(b.drive.device().sdo_stats().aborts_received, 1U);
}

TEST(SdoServer, NewInitiateReplacesATransferInProgress) {
  SdoBench b;
  EXPECT_EQ(b.rig.request("603#21002F000C000000"), "583#60002F0000000000");
  EXPECT_EQ(b.rig.request("603#4061600000000000"), "583#4F6160000A000000");
  EXPECT_EQ(b.rig.request("603#0068656C6C6F2077"), "583#8000000001000405");
}

TEST(SdoServer, NotAnsweredInStoppedNorWhenSilentNorForShortFrames) {
  SdoBench b;
  b.rig.command({"000#0203"});  // NMT stop
  EXPECT_EQ(b.rig.request("603#4061600000000000"), "<0 frames:>");
  b.rig.command({"000#8003"});  // pre-operational
  EXPECT_EQ(b.rig.request("603#4061600000000000"), "583#4F6160000A000000");
  b.rig.command({"000#0103"});  // operational: SDO still served
  EXPECT_EQ(b.rig.request("603#4061600000000000"), "583#4F6160000A000000");
  EXPECT_EQ(b.rig.request("603#40616000"), "<0 frames:>");  // not 8 bytes
  b.drive.comm_faults().sdo_silent = true;
  EXPECT_EQ(b.rig.request("603#4061600000000000"), "<0 frames:>");
  b.drive.comm_faults().sdo_silent = false;
  EXPECT_EQ(b.rig.request("603#4061600000000000"), "583#4F6160000A000000");
  // Requests for another node are not ours.
  EXPECT_EQ(b.rig.request("604#4061600000000000"), "<0 frames:>");
}

TEST(SdoServer, StoppedDropsATransferInProgress) {
  SdoBench b;
  EXPECT_EQ(b.rig.request("603#4008100000000000"), "583#410810000F000000");
  b.rig.command({"000#0203", "000#8003"});
  EXPECT_EQ(b.rig.request("603#6000000000000000"), "583#8000000001000405");
}

}  // namespace
}  // namespace ilcan::sim::test
