// SDO client: byte-exact frames against hand-worked CiA 301 examples, every protocol error and
// the abort it sends, timeouts, refused sends; then the configure-time runner over a
// SimNetwork against a scripted SDO server, with seeded random transfer lengths.
#include "ilcan/drivers/sdo_client.hpp"

#include <gtest/gtest.h>

#include <random>
#include <string>
#include <vector>

#include "canopen_test_support.hpp"
#include "ilcan/drivers/sdo_runner.hpp"
#include "ilcan/drivers/sim_bus.hpp"
#include "test_options.hpp"

namespace ilcan::drivers::canopen {
namespace {

using test_support::frame;
using test_support::RecordingBus;
using test_support::rx;
using test_support::ScriptedNode;
using test_support::text;

std::vector<std::uint8_t> bytes(const std::string& s) { return {s.begin(), s.end()}; }

// The real-time-capable members are noexcept.
static_assert(noexcept(std::declval<SdoClient&>().on_frame(std::declval<const RxFrame&>())));
static_assert(noexcept(std::declval<SdoClient&>().poll(0)));
static_assert(noexcept(std::declval<SdoClient&>().start_upload(0, 0, {}, 0, 0)));
static_assert(noexcept(std::declval<SdoClient&>().start_download(0, 0, {}, 0, 0)));
static_assert(noexcept(std::declval<SdoClient&>().cancel(0)));

// Frame helpers are constexpr: the hand-worked expedited download of 0x1017 = 100 to node 5.
static_assert(sdo_frame(0x605, 0x2B, 0x1017, 0, 100).data[0] == 0x2B);
static_assert(sdo_frame(0x605, 0x2B, 0x1017, 0, 100).data[1] == 0x17);
static_assert(sdo_frame(0x605, 0x2B, 0x1017, 0, 100).data[2] == 0x10);
static_assert(sdo_frame(0x605, 0x2B, 0x1017, 0, 100).data[4] == 0x64);
static_assert(sdo_data_u32(sdo_abort_frame(0x585, 0x1017, 0, 0x06090030)) == 0x06090030);

struct Fixture {
  RecordingBus bus{1};
  SdoClient c{bus, 0, 5};
  void reply(const std::string& t) { c.on_frame(rx(frame(t))); }
  std::string last() const { return text(bus.sent.back().second); }
};

TEST(SdoClient, RejectsBadNodeAndInterface) {
  RecordingBus bus{1};
  EXPECT_THROW(SdoClient(bus, 0, 0), std::invalid_argument);
  EXPECT_THROW(SdoClient(bus, 0, 128), std::invalid_argument);
  EXPECT_THROW(SdoClient(bus, 1, 5), std::invalid_argument);
}

TEST(SdoClient, ExpeditedDownloadU16MatchesCia301Example) {
  Fixture f;
  const std::vector<std::uint8_t> v{0x64, 0x00};  // 0x1017 = 100 ms
  ASSERT_TRUE(f.c.start_download(0x1017, 0, v, 0));
  ASSERT_EQ(f.bus.sent.size(), 1U);
  EXPECT_EQ(f.last(), "605#2B17100064000000");
  EXPECT_EQ(f.c.status(), SdoStatus::kInProgress);
  f.reply("585#6017100000000000");
  EXPECT_EQ(f.c.status(), SdoStatus::kDone);
  EXPECT_FALSE(f.c.segmented());
  EXPECT_EQ(f.c.size(), 2U);
  EXPECT_EQ(f.bus.sent.size(), 1U) << "nothing more to send";
}

TEST(SdoClient, ExpeditedDownloadSizesSetN) {
  struct Case {
    std::vector<std::uint8_t> data;
    std::string frame;
  };
  const std::vector<Case> cases{
      {{0x0A}, "60A#2F6060000A000000"},                    // I8 0x6060 = 10 → n = 3
      {{0x01, 0x02, 0x03}, "60A#2760600001020300"},        // 3 bytes → n = 1
      {{0x78, 0x56, 0x34, 0x12}, "60A#2360600078563412"},  // U32 → n = 0
  };
  for (const Case& k : cases) {
    RecordingBus bus;
    SdoClient c(bus, 0, 10);
    ASSERT_TRUE(c.start_download(0x6060, 0, k.data, 0));
    EXPECT_EQ(text(bus.sent.at(0).second), k.frame);
  }
}

TEST(SdoClient, ExpeditedUploadMatchesCia301Example) {
  Fixture f;
  std::array<std::uint8_t, 8> buf{};
  ASSERT_TRUE(f.c.start_upload(0x1017, 0, buf, 0));
  EXPECT_EQ(f.last(), "605#4017100000000000");
  f.reply("585#4B17100064000000");  // e = s = 1, n = 2: two bytes
  ASSERT_EQ(f.c.status(), SdoStatus::kDone);
  ASSERT_EQ(f.c.data().size(), 2U);
  EXPECT_EQ(f.c.data()[0], 0x64);
  EXPECT_EQ(f.c.data()[1], 0x00);
  EXPECT_TRUE(f.c.size_indicated());
  EXPECT_EQ(f.bus.sent.size(), 1U);
}

TEST(SdoClient, ExpeditedUploadWithoutSizeTakesFourBytes) {
  Fixture f;
  std::array<std::uint8_t, 8> buf{};
  ASSERT_TRUE(f.c.start_upload(0x6076, 0, buf, 0));
  f.reply("585#42766000E8030000");
  ASSERT_EQ(f.c.status(), SdoStatus::kDone);
  EXPECT_FALSE(f.c.size_indicated());
  ASSERT_EQ(f.c.size(), 4U);
  EXPECT_EQ(f.c.data()[0], 0xE8);
  EXPECT_EQ(f.c.data()[1], 0x03);
}

TEST(SdoClient, SegmentedDownloadMatchesHandWorkedFrames) {
  Fixture f;
  const auto d = bytes("0123456789");
  ASSERT_TRUE(f.c.start_download(0x1008, 0, d, 0));
  EXPECT_EQ(f.last(), "605#210810000A000000");  // s = 1, size 10
  f.reply("585#6008100000000000");
  EXPECT_EQ(f.last(), "605#0030313233343536");  // t = 0, n = 0, c = 0, "0123456"
  f.reply("585#2000000000000000");
  EXPECT_EQ(f.last(), "605#1937383900000000");  // t = 1, n = 4, c = 1, "789"
  EXPECT_EQ(f.c.status(), SdoStatus::kInProgress);
  f.reply("585#3000000000000000");
  EXPECT_EQ(f.c.status(), SdoStatus::kDone);
  EXPECT_TRUE(f.c.segmented());
  EXPECT_EQ(f.c.segments(), 2U);
  EXPECT_EQ(f.c.size(), 10U);
  EXPECT_EQ(f.bus.sent.size(), 3U);
}

TEST(SdoClient, SegmentedUploadMatchesHandWorkedFrames) {
  Fixture f;
  std::array<std::uint8_t, 32> buf{};
  ASSERT_TRUE(f.c.start_upload(0x1008, 0, buf, 0));
  EXPECT_EQ(f.last(), "605#4008100000000000");
  f.reply("585#410810000A000000");  // segmented, size 10
  EXPECT_EQ(f.last(), "605#6000000000000000");
  f.reply("585#0030313233343536");
  EXPECT_EQ(f.last(), "605#7000000000000000");  // toggle 1
  f.reply("585#1937383900000000");
  ASSERT_EQ(f.c.status(), SdoStatus::kDone);
  EXPECT_EQ(std::string(f.c.data().begin(), f.c.data().end()), "0123456789");
  EXPECT_EQ(f.c.indicated_size(), 10U);
  EXPECT_EQ(f.bus.sent.size(), 3U);
}

TEST(SdoClient, SegmentedUploadWithoutSizeEndsAtLastSegment) {
  Fixture f;
  std::array<std::uint8_t, 32> buf{};
  ASSERT_TRUE(f.c.start_upload(0x1008, 0, buf, 0));
  f.reply("585#4008100000000000");  // segmented, no size
  f.reply("585#0941424300000000");  // t = 0, n = 4, c = 1: "ABC"
  ASSERT_EQ(f.c.status(), SdoStatus::kDone);
  EXPECT_FALSE(f.c.size_indicated());
  EXPECT_EQ(std::string(f.c.data().begin(), f.c.data().end()), "ABC");
}

TEST(SdoClient, EmptyDownloadIsOneEmptyLastSegment) {
  Fixture f;
  ASSERT_TRUE(f.c.start_download(0x1008, 0, {}, 0));
  EXPECT_EQ(f.last(), "605#2108100000000000");
  f.reply("585#6008100000000000");
  EXPECT_EQ(f.last(), "605#0F00000000000000");  // t = 0, n = 7, c = 1
  f.reply("585#2000000000000000");
  EXPECT_EQ(f.c.status(), SdoStatus::kDone);
}

TEST(SdoClient, ServerAbortIsDecodedAndNotAnswered) {
  Fixture f;
  const std::vector<std::uint8_t> v{0x64, 0x00};
  ASSERT_TRUE(f.c.start_download(0x1017, 0, v, 0));
  f.reply("585#8017100030000906");
  EXPECT_EQ(f.c.status(), SdoStatus::kAborted);
  EXPECT_EQ(f.c.error(), SdoError::kServerAbort);
  EXPECT_EQ(f.c.abort_code(), 0x06090030U);
  EXPECT_EQ(f.c.abort_text(), "invalid value for parameter (download only)");
  EXPECT_EQ(f.c.describe(),
            "node 5: SDO download 0x1017:00 aborted by the device: 0x06090030 invalid value for "
            "parameter (download only)");
  EXPECT_EQ(f.bus.sent.size(), 1U) << "an abort is not answered";
}

TEST(SdoClient, ServerAbortDuringSegments) {
  Fixture f;
  std::array<std::uint8_t, 32> buf{};
  ASSERT_TRUE(f.c.start_upload(0x1008, 0, buf, 0));
  f.reply("585#410810000A000000");
  f.reply("585#8008100000000008");
  EXPECT_EQ(f.c.status(), SdoStatus::kAborted);
  EXPECT_EQ(f.c.abort_code(), 0x08000000U);
  EXPECT_EQ(f.c.abort_text(), "general error");
}

TEST(SdoClient, TimeoutSendsAbortAndNamesTheObject) {
  Fixture f;
  std::array<std::uint8_t, 8> buf{};
  ASSERT_TRUE(f.c.start_upload(0x1017, 0, buf, 1'000, 100'000'000));
  EXPECT_EQ(f.c.deadline_ns(), 100'001'000);
  EXPECT_EQ(f.c.poll(100'000'999), SdoStatus::kInProgress);
  EXPECT_EQ(f.c.poll(100'001'000), SdoStatus::kTimedOut);
  EXPECT_EQ(f.c.error(), SdoError::kTimeout);
  EXPECT_EQ(f.last(), "605#8017100000000405");  // abort 0x05040000
  EXPECT_EQ(f.c.describe(), "node 5: SDO upload 0x1017:00 timed out after 100 ms (no response)");
  EXPECT_EQ(f.c.deadline_ns(), kSdoNoDeadline);
  // A late response is ignored.
  f.reply("585#4B17100064000000");
  EXPECT_EQ(f.c.status(), SdoStatus::kTimedOut);
  EXPECT_EQ(f.c.ignored_frames(), 1U);
}

TEST(SdoClient, SegmentDeadlineIsArmedByTheNextPoll) {
  Fixture f;
  std::array<std::uint8_t, 32> buf{};
  ASSERT_TRUE(f.c.start_upload(0x1008, 0, buf, 0, 100'000'000));
  f.reply("585#410810000A000000");  // segment request sent from on_frame
  EXPECT_EQ(f.c.deadline_ns(), kSdoNoDeadline);
  EXPECT_EQ(f.c.poll(50'000'000), SdoStatus::kInProgress);  // arms 50 ms + 100 ms
  EXPECT_EQ(f.c.deadline_ns(), 150'000'000);
  EXPECT_EQ(f.c.poll(149'999'999), SdoStatus::kInProgress);
  EXPECT_EQ(f.c.poll(150'000'000), SdoStatus::kTimedOut);
  EXPECT_EQ(f.c.describe(),
            "node 5: SDO upload 0x1008:00 timed out after 100 ms waiting for the response to "
            "segment 1 (0 of 10 bytes transferred)");
}

TEST(SdoClient, UploadToggleErrorAborts) {
  Fixture f;
  std::array<std::uint8_t, 32> buf{};
  ASSERT_TRUE(f.c.start_upload(0x1008, 0, buf, 0));
  f.reply("585#410810000A000000");
  f.reply("585#1030313233343536");  // toggle 1 where 0 is due
  EXPECT_EQ(f.c.status(), SdoStatus::kAborted);
  EXPECT_EQ(f.c.error(), SdoError::kToggle);
  EXPECT_EQ(f.last(), "605#8008100000000305");  // abort 0x05030000
  EXPECT_EQ(f.c.describe(),
            "node 5: SDO upload 0x1008:00 aborted by the master (0x05030000 toggle bit not "
            "alternated): segment 1 toggle bit 0 expected, found 1");
}

TEST(SdoClient, UploadToggleErrorOnSecondSegment) {
  Fixture f;
  std::array<std::uint8_t, 32> buf{};
  ASSERT_TRUE(f.c.start_upload(0x1008, 0, buf, 0));
  f.reply("585#4108100014000000");  // 20 bytes
  f.reply("585#0030313233343536");
  f.reply("585#0030313233343536");  // toggle 0 again
  EXPECT_EQ(f.c.error(), SdoError::kToggle);
  EXPECT_EQ(f.c.expected(), 1U);
  EXPECT_EQ(f.c.found(), 0U);
}

TEST(SdoClient, DownloadToggleErrorAborts) {
  Fixture f;
  const auto d = bytes("0123456789");
  ASSERT_TRUE(f.c.start_download(0x1008, 0, d, 0));
  f.reply("585#6008100000000000");
  f.reply("585#3000000000000000");  // toggle 1 for segment 1
  EXPECT_EQ(f.c.error(), SdoError::kToggle);
  EXPECT_EQ(f.last(), "605#8008100000000305");
}

TEST(SdoClient, UnexpectedCommandSpecifierAborts) {
  Fixture f;
  std::array<std::uint8_t, 8> buf{};
  ASSERT_TRUE(f.c.start_upload(0x1017, 0, buf, 0));
  f.reply("585#6017100000000000");  // a download response to an upload
  EXPECT_EQ(f.c.error(), SdoError::kCommand);
  EXPECT_EQ(f.last(), "605#8017100001000405");  // abort 0x05040001
  EXPECT_EQ(f.c.describe(),
            "node 5: SDO upload 0x1017:00 aborted by the master (0x05040001 client/server command "
            "specifier not valid or unknown): initiate upload response (scs 2) expected, found "
            "initiate download response (scs 3)");
}

TEST(SdoClient, BlockTransferResponseIsAnUnexpectedCommand) {
  Fixture f;
  const auto d = bytes("0123456789");
  ASSERT_TRUE(f.c.start_download(0x1008, 0, d, 0));
  f.reply("585#C008100000000000");  // scs 6
  EXPECT_EQ(f.c.error(), SdoError::kCommand);
  EXPECT_EQ(f.c.found(), 6U);
}

TEST(SdoClient, WrongMultiplexerAborts) {
  Fixture f;
  std::array<std::uint8_t, 8> buf{};
  ASSERT_TRUE(f.c.start_upload(0x6061, 0, buf, 0));
  f.reply("585#4F6060000A000000");  // answer for 0x6060:00
  EXPECT_EQ(f.c.error(), SdoError::kMultiplexer);
  EXPECT_EQ(f.last(), "605#8061600043000406");  // abort 0x06040043
  EXPECT_NE(f.c.describe().find("response for 0x6061:00 expected, found 0x6060:00"),
            std::string::npos)
      << f.c.describe();
}

TEST(SdoClient, ShortResponseAborts) {
  Fixture f;
  std::array<std::uint8_t, 8> buf{};
  ASSERT_TRUE(f.c.start_upload(0x1017, 0, buf, 0));
  f.reply("585#4B171000");
  EXPECT_EQ(f.c.error(), SdoError::kFrameLength);
  EXPECT_EQ(f.last(), "605#8017100000000008");
  EXPECT_NE(f.c.describe().find("8-byte response expected, found 4 bytes"), std::string::npos);
}

TEST(SdoClient, UploadLargerThanBufferAborts) {
  {
    Fixture f;
    std::array<std::uint8_t, 2> buf{};
    ASSERT_TRUE(f.c.start_upload(0x6076, 0, buf, 0));
    f.reply("585#43766000E8030000");  // 4 bytes expedited
    EXPECT_EQ(f.c.error(), SdoError::kBufferTooSmall);
    EXPECT_EQ(f.last(), "605#8076600005000405");  // 0x05040005 out of memory
  }
  {
    Fixture f;
    std::array<std::uint8_t, 50> buf{};
    ASSERT_TRUE(f.c.start_upload(0x1008, 0, buf, 0));
    f.reply("585#4108100064000000");  // 100 bytes indicated
    EXPECT_EQ(f.c.error(), SdoError::kBufferTooSmall);
    EXPECT_EQ(f.c.expected(), 50U);
    EXPECT_EQ(f.c.found(), 100U);
  }
  {
    Fixture f;  // size not indicated: found out while the segments come
    std::array<std::uint8_t, 10> buf{};
    ASSERT_TRUE(f.c.start_upload(0x1008, 0, buf, 0));
    f.reply("585#4008100000000000");
    f.reply("585#0030313233343536");
    f.reply("585#1030313233343536");
    EXPECT_EQ(f.c.error(), SdoError::kBufferTooSmall);
  }
}

TEST(SdoClient, SegmentsDisagreeingWithIndicatedSizeAbort) {
  {
    Fixture f;
    std::array<std::uint8_t, 32> buf{};
    ASSERT_TRUE(f.c.start_upload(0x1008, 0, buf, 0));
    f.reply("585#4108100008000000");  // 8 bytes indicated
    f.reply("585#0030313233343536");
    f.reply("585#1030313233343536");  // 14 > 8
    EXPECT_EQ(f.c.error(), SdoError::kSizeMismatch);
    EXPECT_EQ(f.last(), "605#8008100012000706");  // 0x06070012 too long
  }
  {
    Fixture f;
    std::array<std::uint8_t, 32> buf{};
    ASSERT_TRUE(f.c.start_upload(0x1008, 0, buf, 0));
    f.reply("585#410810000A000000");  // 10 indicated
    f.reply("585#0130313233343536");  // 7 bytes, last
    EXPECT_EQ(f.c.error(), SdoError::kSizeMismatch);
    EXPECT_EQ(f.last(), "605#8008100013000706");  // 0x06070013 too short
    EXPECT_NE(f.c.describe().find("10 bytes expected (size indicated by the device), segments "
                                  "carry 7"),
              std::string::npos)
        << f.c.describe();
  }
}

TEST(SdoClient, OneTransferAtATime) {
  Fixture f;
  std::array<std::uint8_t, 8> buf{};
  ASSERT_TRUE(f.c.start_upload(0x1017, 0, buf, 0));
  EXPECT_FALSE(f.c.start_upload(0x1018, 1, buf, 0));
  EXPECT_FALSE(f.c.start_download(0x1017, 0, buf, 0));
  EXPECT_EQ(f.c.index(), 0x1017);
  EXPECT_EQ(f.bus.sent.size(), 1U);
  f.reply("585#4B17100064000000");
  EXPECT_TRUE(f.c.start_upload(0x1018, 1, buf, 0)) << "a finished transfer frees the channel";
}

TEST(SdoClient, IgnoresFramesNotForIt) {
  Fixture f;
  std::array<std::uint8_t, 8> buf{};
  EXPECT_FALSE(f.c.on_frame(rx(frame("585#4B17100064000000"))));  // idle
  EXPECT_EQ(f.c.ignored_frames(), 1U);
  ASSERT_TRUE(f.c.start_upload(0x1017, 0, buf, 0));
  EXPECT_FALSE(f.c.on_frame(rx(frame("586#4B17100064000000"))));     // other node
  EXPECT_FALSE(f.c.on_frame(rx(frame("585#4B17100064000000"), 1)));  // other interface
  RxFrame echo = rx(frame("585#4B17100064000000"));
  echo.tx_echo = true;
  EXPECT_FALSE(f.c.on_frame(echo));
  CanFrame remote = frame("585#");
  remote.flags = kRemote;
  EXPECT_FALSE(f.c.on_frame(rx(remote)));
  CanFrame ext = frame("585#4B17100064000000");
  ext.flags = kExtended;
  EXPECT_FALSE(f.c.on_frame(rx(ext)));
  EXPECT_EQ(f.c.status(), SdoStatus::kInProgress);
  EXPECT_TRUE(f.c.on_frame(rx(frame("585#4B17100064000000"))));
  EXPECT_EQ(f.c.status(), SdoStatus::kDone);
}

TEST(SdoClient, RefusedRequestIsRetriedByPoll) {
  Fixture f;
  std::array<std::uint8_t, 8> buf{};
  f.bus.refuse = BusStatus::kNoBuffers;
  ASSERT_TRUE(f.c.start_upload(0x1017, 0, buf, 0));
  EXPECT_TRUE(f.c.tx_pending());
  EXPECT_EQ(f.c.poll(1'000), SdoStatus::kInProgress);
  EXPECT_TRUE(f.bus.sent.empty());
  f.bus.refuse = BusStatus::kOk;
  EXPECT_EQ(f.c.poll(2'000), SdoStatus::kInProgress);
  EXPECT_FALSE(f.c.tx_pending());
  EXPECT_EQ(f.bus.sent_texts(), std::vector<std::string>{"605#4017100000000000"});
}

TEST(SdoClient, CancelSendsTheCallersAbortCode) {
  Fixture f;
  std::array<std::uint8_t, 8> buf{};
  f.c.cancel();  // idle: nothing
  EXPECT_TRUE(f.bus.sent.empty());
  ASSERT_TRUE(f.c.start_upload(0x1017, 0, buf, 0));
  f.c.cancel(kAbortLocalControl);
  EXPECT_EQ(f.c.status(), SdoStatus::kAborted);
  EXPECT_EQ(f.c.error(), SdoError::kCancelled);
  EXPECT_EQ(f.last(), "605#8017100021000008");
  f.c.reset();
  EXPECT_EQ(f.c.status(), SdoStatus::kIdle);
  EXPECT_EQ(f.c.abort_code(), 0U);
}

TEST(SdoClient, StatusAndErrorNames) {
  EXPECT_EQ(to_string(SdoStatus::kTimedOut), "timed out");
  EXPECT_EQ(to_string(SdoStatus::kDone), "done");
  EXPECT_EQ(to_string(SdoError::kToggle), "toggle bit error");
  EXPECT_EQ(sdo_abort_text(0x12345678), "unknown abort code");
}

// --- The runner over a SimNetwork ----------------------------------------------------------

struct SimFixture {
  SimNetwork net{7};
  std::size_t bus = net.add_bus({"sim0", {1'000'000, 0}, 0.0, 0.0});
  SimPort& master = net.attach([&] {
    SimPortConfig c;
    c.buses = {bus};
    return c;
  }());
  ScriptedNode node{net, bus, 5};
  SdoRunner runner{master, sim_clock(net, [this](std::int64_t t) { node.step(t); })};
};

TEST(SdoRunner, TypedUploadAndDownload) {
  SimFixture s;
  s.node.set_value<std::uint16_t>(0x1017, 0, 250);
  s.node.set_value<std::int8_t>(0x6061, 0, -3);
  s.node.set_value<std::uint32_t>(0x6076, 0, 1'500'000);
  EXPECT_EQ(s.runner.upload_value<std::uint16_t>(0, 5, 0x1017, 0), 250);
  EXPECT_EQ(s.runner.upload_value<std::int8_t>(0, 5, 0x6061, 0), -3);
  EXPECT_EQ(s.runner.upload_value<std::uint32_t>(0, 5, 0x6076, 0), 1'500'000U);
  s.runner.download_value<std::int16_t>(0, 5, 0x605A, 0, -2);
  EXPECT_EQ(s.node.value(0x605A, 0), 0xFFFEU);
  ASSERT_EQ(s.node.writes.size(), 1U);
  EXPECT_EQ(s.node.writes[0].second.size(), 2U);
  EXPECT_GT(s.net.now_ns(), 0);
  EXPECT_LT(s.net.now_ns(), 5'000'000) << "four expedited transfers take well under 5 ms";
}

TEST(SdoRunner, TimeoutErrorNamesNodeObjectAndWhat) {
  SimFixture s;
  s.node.set_value<std::int8_t>(0x6061, 0, 10);
  s.node.silent = true;
  const std::int64_t t0 = s.net.now_ns();
  try {
    (void)s.runner.upload_value<std::int8_t>(0, 5, 0x6061, 0, 100'000'000);
    FAIL() << "no exception";
  } catch (const SdoTransferError& e) {
    EXPECT_STREQ(e.what(), "node 5: SDO upload 0x6061:00 timed out after 100 ms (no response)");
    EXPECT_EQ(e.node(), 5);
    EXPECT_EQ(e.index(), 0x6061);
    EXPECT_EQ(e.status(), SdoStatus::kTimedOut);
    EXPECT_EQ(e.abort_code(), kAbortTimeout);
  }
  const std::int64_t elapsed = s.net.now_ns() - t0;
  EXPECT_GE(elapsed, 100'000'000);
  EXPECT_LT(elapsed, 100'300'000);
  s.runner.wait(1'000'000);
  EXPECT_EQ(s.node.aborts_received, std::vector<std::uint32_t>{kAbortTimeout});
}

TEST(SdoRunner, DeviceAbortErrorText) {
  SimFixture s;
  s.node.abort_write[test_support::key(0x1017, 0)] = 0x06090030;
  try {
    s.runner.download_value<std::uint16_t>(0, 5, 0x1017, 0, 100);
    FAIL() << "no exception";
  } catch (const SdoTransferError& e) {
    EXPECT_STREQ(e.what(),
                 "node 5: SDO download 0x1017:00 aborted by the device: 0x06090030 invalid value "
                 "for parameter (download only)");
    EXPECT_EQ(e.error(), SdoError::kServerAbort);
  }
  try {
    (void)s.runner.upload_value<std::uint16_t>(0, 5, 0x2222, 7);
    FAIL() << "no exception";
  } catch (const SdoTransferError& e) {
    EXPECT_STREQ(e.what(),
                 "node 5: SDO upload 0x2222:07 aborted by the device: 0x06020000 object does not "
                 "exist in the object dictionary");
  }
}

TEST(SdoRunner, TypeSizeMismatchIsAnError) {
  SimFixture s;
  s.node.set_value<std::uint16_t>(0x6061, 0, 10);
  try {
    (void)s.runner.upload_value<std::int8_t>(0, 5, 0x6061, 0);
    FAIL() << "no exception";
  } catch (const std::runtime_error& e) {
    EXPECT_STREQ(e.what(), "node 5: SDO upload 0x6061:00 returned 2 bytes, expected 1 (I8)");
  }
  // Size not indicated: four bytes come, the low ones are the value.
  s.node.expedited_without_size = true;
  EXPECT_EQ(s.runner.upload_value<std::int8_t>(0, 5, 0x6061, 0), 10);
}

TEST(SdoRunner, SegmentTimeoutNamesTheSegment) {
  SimFixture s;
  s.node.set(0x1008, 0, bytes("this is thirty bytes of name.."));
  s.node.silent_after_segments = 2;
  try {
    (void)s.runner.upload(0, 5, 0x1008, 0, 20'000'000);
    FAIL() << "no exception";
  } catch (const SdoTransferError& e) {
    EXPECT_STREQ(e.what(),
                 "node 5: SDO upload 0x1008:00 timed out after 20 ms waiting for the response to "
                 "segment 3 (14 of 30 bytes transferred)");
  }
}

TEST(SdoRunner, ServerToggleErrorSurfacesAsClientAbort) {
  SimFixture s;
  s.node.set(0x1008, 0, bytes("0123456789abcdefghij"));
  s.node.wrong_toggle_at_segment = 1;
  try {
    (void)s.runner.upload(0, 5, 0x1008, 0);
    FAIL() << "no exception";
  } catch (const SdoTransferError& e) {
    EXPECT_EQ(e.error(), SdoError::kToggle);
    EXPECT_EQ(e.abort_code(), kAbortToggle);
    EXPECT_NE(std::string(e.what()).find("segment 2 toggle bit 1 expected, found 0"),
              std::string::npos)
        << e.what();
  }
  s.runner.wait(1'000'000);
  EXPECT_EQ(s.node.aborts_received, std::vector<std::uint32_t>{kAbortToggle});
}

TEST(SdoRunner, NamesTheInterfaceOnAMultiBusMaster) {
  SimNetwork net{3};
  const std::size_t b0 = net.add_bus({"can0", {1'000'000, 0}, 0.0, 0.0});
  const std::size_t b1 = net.add_bus({"can1", {1'000'000, 0}, 0.0, 0.0});
  SimPortConfig mc;
  mc.buses = {b0, b1};
  SimPort& master = net.attach(mc);
  ScriptedNode node(net, b1, 3);
  node.abort_write[test_support::key(0x1017, 0)] = 0x06090030;
  SdoRunner runner(master, sim_clock(net, [&](std::int64_t t) { node.step(t); }));
  try {
    runner.download_value<std::uint16_t>(1, 3, 0x1017, 0, 100);
    FAIL() << "no exception";
  } catch (const SdoTransferError& e) {
    EXPECT_STREQ(e.what(),
                 "node 3 on can1: SDO download 0x1017:00 aborted by the device: 0x06090030 "
                 "invalid value for parameter (download only)");
    EXPECT_EQ(e.iface(), 1U);
  }
  // Node 3 is not on can0: no answer there.
  EXPECT_THROW((void)runner.upload_value<std::uint16_t>(0, 3, 0x1017, 0, 5'000'000),
               SdoTransferError);
}

TEST(SdoRunner, CollectsEmcyAndWaitsForFrames) {
  SimFixture s;
  Emcy e;
  e.node = 5;
  e.code = kEmcyOverCurrent;
  e.error_register = 0x03;
  s.node.send(encode_emcy(e));
  std::vector<std::uint32_t> seen;
  const auto hit = s.runner.wait_for(
      [&](const RxFrame& r) {
        seen.push_back(r.frame.id);
        return r.frame.id == 0x085;
      },
      10'000'000);
  ASSERT_TRUE(hit.has_value());
  EXPECT_EQ(hit->frame.data[0], 0x10);
  ASSERT_TRUE(s.runner.last_emcy(0, 5).has_value());
  EXPECT_EQ(s.runner.last_emcy(0, 5)->code, kEmcyOverCurrent);
  EXPECT_FALSE(s.runner.last_emcy(0, 6).has_value());
  const std::int64_t t0 = s.net.now_ns();
  EXPECT_FALSE(s.runner.wait_for([](const RxFrame&) { return true; }, 3'000'000).has_value());
  EXPECT_GE(s.net.now_ns() - t0, 3'000'000);
}

TEST(SdoRunner, SendNmtReachesTheNode) {
  SimFixture s;
  s.runner.send_nmt(0, NmtCommand::kStart, 5);
  s.runner.send_nmt(0, NmtCommand::kStop, 0);
  s.runner.wait(1'000'000);
  ASSERT_EQ(s.node.nmt_log.size(), 2U);
  EXPECT_EQ(s.node.nmt_log[0].command, NmtCommand::kStart);
  EXPECT_EQ(s.node.nmt_state, NmtState::kStopped);
}

TEST(SdoRunner, ObserverSeesEveryFrame) {
  SimNetwork net{1};
  const std::size_t b = net.add_bus({"sim0", {1'000'000, 0}, 0.0, 0.0});
  SimPortConfig mc;
  mc.buses = {b};
  SimPort& master = net.attach(mc);
  ScriptedNode node(net, b, 9);
  node.set_value<std::uint16_t>(0x1017, 0, 10);
  std::vector<std::uint32_t> ids;
  SdoRunner runner(master, sim_clock(net, [&](std::int64_t t) { node.step(t); }),
                   [&](const RxFrame& r) { ids.push_back(r.frame.id); });
  runner.wait(35'000'000);  // heartbeats every 10 ms
  EXPECT_EQ(ids, (std::vector<std::uint32_t>{0x709, 0x709, 0x709}));
  EXPECT_EQ(runner.upload_value<std::uint16_t>(0, 9, 0x1017, 0), 10);
  EXPECT_EQ(ids.back(), 0x589U);
}

// Seeded property: download then upload random byte strings of random length through the
// scripted server; they round-trip, and the segment count is ceil(n / 7) for n > 4.
TEST(SdoRunner, RandomLengthsRoundTrip) {
  SimFixture s;
  std::mt19937_64 rng(ilcan::test::seed());
  const std::uint64_t cases = std::max<std::uint64_t>(1, ilcan::test::count() / 20);
  for (std::uint64_t k = 0; k < cases; ++k) {
    const std::size_t n = std::uniform_int_distribution<std::size_t>(0, 300)(rng);
    std::vector<std::uint8_t> d(n);
    for (auto& b : d) b = static_cast<std::uint8_t>(rng());
    const auto sub = static_cast<std::uint8_t>(k & 0xFF);
    s.node.requests.clear();
    s.runner.download(0, 5, 0x2000, sub, d);
    ASSERT_EQ(s.node.od.at(test_support::key(0x2000, sub)), d)
        << "n=" << n << " seed=" << ilcan::test::seed();
    const std::size_t segs = (n >= 1 && n <= 4) ? 0 : std::max<std::size_t>(1, (n + 6) / 7);
    EXPECT_EQ(s.node.requests.size(), 1 + segs) << "n=" << n;
    EXPECT_EQ(s.runner.upload(0, 5, 0x2000, sub), d) << "n=" << n;
  }
}

// Seeded property: a server that flips the toggle bit at a random segment always ends in a
// toggle abort, and the device receives 0x05030000.
TEST(SdoRunner, RandomToggleFaultsAlwaysAbort) {
  SimFixture s;
  std::mt19937_64 rng(ilcan::test::seed() ^ 0x5D0);
  const std::uint64_t cases = std::max<std::uint64_t>(1, ilcan::test::count() / 50);
  for (std::uint64_t k = 0; k < cases; ++k) {
    const std::size_t n = std::uniform_int_distribution<std::size_t>(5, 120)(rng);
    const int segs = static_cast<int>((n + 6) / 7);
    s.node.wrong_toggle_at_segment = std::uniform_int_distribution<int>(0, segs - 1)(rng);
    s.node.set(0x2001, 0, std::vector<std::uint8_t>(n, 0xA5));
    s.node.aborts_received.clear();
    const bool upload = (rng() & 1) != 0;
    try {
      if (upload)
        (void)s.runner.upload(0, 5, 0x2001, 0);
      else
        s.runner.download(0, 5, 0x2001, 0, std::vector<std::uint8_t>(n, 0x5A));
      FAIL() << "no toggle error for n=" << n;
    } catch (const SdoTransferError& e) {
      EXPECT_EQ(e.error(), SdoError::kToggle) << e.what();
    }
    s.runner.wait(500'000);
    EXPECT_EQ(s.node.aborts_received, std::vector<std::uint32_t>{kAbortToggle});
  }
}

}  // namespace
}  // namespace ilcan::drivers::canopen
