// NMT command frames, their decoding, the device-side NMT state change, and the SYNC producer
// with and without counter.
#include "ilcan/drivers/nmt.hpp"

#include <gtest/gtest.h>

#include <array>
#include <stdexcept>
#include <vector>

#include "canopen_test_support.hpp"
#include "ilcan/drivers/sim_bus.hpp"

namespace ilcan::drivers::canopen {
namespace {

using test_support::frame;
using test_support::RecordingBus;
using test_support::text;

static_assert(noexcept(nmt_frame(NmtCommand::kStart, 1)));
static_assert(noexcept(std::declval<SyncProducer&>().next()));
static_assert(noexcept(std::declval<SyncProducer&>().send(std::declval<CanBus&>(), 0)));
static_assert(noexcept(send_nmt(std::declval<CanBus&>(), 0, NmtCommand::kStart, 1)));
// Compile-time: start node 3 is 000#0103.
static_assert(nmt_frame(NmtCommand::kStart, 3).id == 0 &&
              nmt_frame(NmtCommand::kStart, 3).len == 2 &&
              nmt_frame(NmtCommand::kStart, 3).data[0] == 0x01 &&
              nmt_frame(NmtCommand::kStart, 3).data[1] == 0x03);

TEST(Nmt, CommandFrames) {
  EXPECT_EQ(text(nmt_frame(NmtCommand::kStart, 3)), "000#0103");
  EXPECT_EQ(text(nmt_frame(NmtCommand::kStop, 3)), "000#0203");
  EXPECT_EQ(text(nmt_frame(NmtCommand::kPreOperational, 127)), "000#807F");
  EXPECT_EQ(text(nmt_frame(NmtCommand::kResetNode, 0)), "000#8100");
  EXPECT_EQ(text(nmt_frame(NmtCommand::kResetCommunication, 20)), "000#8214");
}

TEST(Nmt, DecodeAcceptsOnlyWellFormedCommands) {
  NmtRequest r;
  ASSERT_TRUE(decode_nmt(frame("000#0105"), r));
  EXPECT_EQ(r.command, NmtCommand::kStart);
  EXPECT_EQ(r.node, 5);
  ASSERT_TRUE(decode_nmt(frame("000#8200"), r));
  EXPECT_EQ(r.command, NmtCommand::kResetCommunication);
  EXPECT_EQ(r.node, 0);

  r = NmtRequest{NmtCommand::kStop, 9};
  for (const char* bad :
       {"000#01", "000#010500", "000#0305", "000#0180", "000#0005", "001#0105", "080#0105"}) {
    EXPECT_FALSE(decode_nmt(frame(bad), r)) << bad;
    EXPECT_EQ(r.command, NmtCommand::kStop) << "untouched for " << bad;
    EXPECT_EQ(r.node, 9);
  }
  CanFrame remote = frame("000#0105");
  remote.flags = kRemote;
  EXPECT_FALSE(decode_nmt(remote, r));
  CanFrame ext = frame("000#0105");
  ext.flags = kExtended;
  EXPECT_FALSE(decode_nmt(ext, r));
}

TEST(Nmt, AddressingNodeZeroMeansAll) {
  EXPECT_TRUE(nmt_addresses({NmtCommand::kStart, 0}, 7));
  EXPECT_TRUE(nmt_addresses({NmtCommand::kStart, 7}, 7));
  EXPECT_FALSE(nmt_addresses({NmtCommand::kStart, 8}, 7));
}

TEST(Nmt, DeviceStateMachineEveryCommandFromEveryState) {
  for (NmtState from :
       {NmtState::kBootUp, NmtState::kPreOperational, NmtState::kOperational, NmtState::kStopped}) {
    EXPECT_EQ(nmt_next_state(from, NmtCommand::kStart), NmtState::kOperational);
    EXPECT_EQ(nmt_next_state(from, NmtCommand::kStop), NmtState::kStopped);
    EXPECT_EQ(nmt_next_state(from, NmtCommand::kPreOperational), NmtState::kPreOperational);
    EXPECT_EQ(nmt_next_state(from, NmtCommand::kResetNode), NmtState::kBootUp);
    EXPECT_EQ(nmt_next_state(from, NmtCommand::kResetCommunication), NmtState::kBootUp);
  }
  EXPECT_EQ(to_string(NmtCommand::kResetCommunication), "reset communication");
  EXPECT_EQ(to_string(static_cast<NmtCommand>(0x33)), "invalid");
  EXPECT_FALSE(valid_nmt_command(0x03));
}

TEST(Nmt, SendNmtQueuesOneFrame) {
  RecordingBus bus(2);
  EXPECT_EQ(send_nmt(bus, 1, NmtCommand::kPreOperational, 0), BusStatus::kOk);
  ASSERT_EQ(bus.sent.size(), 1U);
  EXPECT_EQ(bus.sent[0].first, 1U);
  EXPECT_EQ(text(bus.sent[0].second), "000#8000");
  EXPECT_EQ(send_nmt(bus, 2, NmtCommand::kStart, 1), BusStatus::kInvalid);
}

TEST(Sync, WithoutCounterIsEmpty) {
  SyncProducer p;
  for (int i = 0; i < 3; ++i) EXPECT_EQ(text(p.next()), "080#");
  EXPECT_EQ(p.counter(), 0);
  EXPECT_EQ(p.produced(), 3U);
}

TEST(Sync, CounterRunsOneToOverflowAndWraps) {
  SyncProducer p(3);
  std::vector<std::string> got;
  for (int i = 0; i < 7; ++i) got.push_back(text(p.next()));
  EXPECT_EQ(got, (std::vector<std::string>{"080#01", "080#02", "080#03", "080#01", "080#02",
                                           "080#03", "080#01"}));
  p.reset();
  EXPECT_EQ(text(p.next()), "080#01");
}

TEST(Sync, CounterOverflow240) {
  SyncProducer p(240);
  for (int i = 1; i <= 240; ++i) ASSERT_EQ(sync_counter(p.next()), i);
  EXPECT_EQ(sync_counter(p.next()), 1);
  SyncProducer two(2);
  EXPECT_EQ(sync_counter(two.next()), 1);
  EXPECT_EQ(sync_counter(two.next()), 2);
  EXPECT_EQ(sync_counter(two.next()), 1);
}

TEST(Sync, ReservedOverflowValuesAreRejected) {
  EXPECT_THROW(SyncProducer(1), std::invalid_argument);
  EXPECT_THROW(SyncProducer(241), std::invalid_argument);
  EXPECT_THROW(SyncProducer(255), std::invalid_argument);
  try {
    SyncProducer p(1);
  } catch (const std::invalid_argument& e) {
    EXPECT_STREQ(e.what(),
                 "SyncProducer: counter overflow value (0x1019) must be 0 (no counter) or 2..240, "
                 "found 1");
  }
}

TEST(Sync, RecognisesSyncFrames) {
  EXPECT_TRUE(is_sync(frame("080#")));
  EXPECT_TRUE(is_sync(frame("080#05")));
  EXPECT_EQ(sync_counter(frame("080#05")), 5);
  EXPECT_FALSE(is_sync(frame("080#0102")));  // 2 bytes: not a SYNC (it would be an error)
  EXPECT_FALSE(is_sync(frame("081#")));      // EMCY of node 1
}

TEST(Sync, RefusedSendDoesNotAdvanceTheCounter) {
  SimNetwork net{1};
  const std::size_t b = net.add_bus({"sim0", {1'000'000, 0}, 0.0, 0.0});
  SimPortConfig c;
  c.buses = {b};
  c.tx_capacity = 1;
  SimPort& master = net.attach(c);
  SimPort& dev = net.attach(c);
  SyncProducer p(10);
  EXPECT_EQ(p.send(master, 0), BusStatus::kOk);
  EXPECT_EQ(p.send(master, 0), BusStatus::kNoBuffers);  // queue of one is full
  EXPECT_EQ(p.counter(), 1);
  EXPECT_EQ(p.produced(), 1U);
  net.advance_by(1'000'000);
  EXPECT_EQ(p.send(master, 0), BusStatus::kOk);
  net.advance_by(1'000'000);
  std::array<RxFrame, 4> rx{};
  ASSERT_EQ(dev.receive(rx), 2U);
  EXPECT_EQ(text(rx[0].frame), "080#01");
  EXPECT_EQ(text(rx[1].frame), "080#02");
}

}  // namespace
}  // namespace ilcan::drivers::canopen
