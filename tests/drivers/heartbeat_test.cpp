// Heartbeat frames and the consumer: loss after the timeout (exact boundary), recovery,
// boot-up detection, arming for nodes never heard, several interfaces, the texts.
#include "ilcan/drivers/heartbeat.hpp"

#include <gtest/gtest.h>

#include <stdexcept>

#include "canopen_test_support.hpp"

namespace ilcan::drivers::canopen {
namespace {

using test_support::frame;
using test_support::RecordingBus;
using test_support::rx;
using test_support::text;

static_assert(
    noexcept(std::declval<HeartbeatConsumer&>().on_frame(std::declval<const RxFrame&>())));
static_assert(noexcept(std::declval<HeartbeatConsumer&>().poll(0)));
static_assert(noexcept(std::declval<HeartbeatConsumer&>().arm(0)));
static_assert(noexcept(std::declval<const HeartbeatConsumer&>().lost_count()));

constexpr std::int64_t kMs = 1'000'000;

TEST(Heartbeat, Frames) {
  EXPECT_EQ(text(heartbeat_frame(5, NmtState::kOperational)), "705#05");
  EXPECT_EQ(text(heartbeat_frame(5, NmtState::kPreOperational)), "705#7F");
  EXPECT_EQ(text(heartbeat_frame(127, NmtState::kStopped)), "77F#04");
  EXPECT_EQ(text(boot_up_frame(20)), "714#00");
}

TEST(Heartbeat, DecodeChecksIdLengthAndState) {
  std::uint8_t node = 0;
  NmtState s = NmtState::kUnknown;
  ASSERT_TRUE(decode_heartbeat(frame("705#05"), node, s));
  EXPECT_EQ(node, 5);
  EXPECT_EQ(s, NmtState::kOperational);
  ASSERT_TRUE(decode_heartbeat(frame("705#85"), node, s)) << "toggle bit 7 is masked";
  EXPECT_EQ(s, NmtState::kOperational);
  ASSERT_TRUE(decode_heartbeat(frame("77F#00"), node, s));
  EXPECT_EQ(node, 127);
  EXPECT_EQ(s, NmtState::kBootUp);
  for (const char* bad : {"700#05", "780#05", "705#", "705#0500", "705#06", "705#7E", "605#05"})
    EXPECT_FALSE(decode_heartbeat(frame(bad), node, s)) << bad;
  CanFrame remote = frame("705#");
  remote.flags = kRemote;
  remote.len = 1;
  EXPECT_FALSE(decode_heartbeat(remote, node, s)) << "a node-guarding request";
}

TEST(HeartbeatConsumer, AddValidates) {
  HeartbeatConsumer c;
  EXPECT_THROW(c.add(0, 0, 100 * kMs), std::invalid_argument);
  EXPECT_THROW(c.add(0, 128, 100 * kMs), std::invalid_argument);
  EXPECT_THROW(c.add(0, 5, 0), std::invalid_argument);
  EXPECT_EQ(c.add(0, 5, 100 * kMs), 0U);
  EXPECT_THROW(c.add(0, 5, 100 * kMs), std::invalid_argument);
  EXPECT_EQ(c.add(1, 5, 100 * kMs), 1U) << "the same id on another interface is another node";
}

TEST(HeartbeatConsumer, LostAfterTimeoutThenRecovered) {
  HeartbeatConsumer c;
  c.add(0, 5, 150 * kMs);
  EXPECT_FALSE(c.poll(10 * kMs).any()) << "not heard, not armed: not timed";
  EXPECT_TRUE(c.on_frame(rx(frame("705#05"))));
  HeartbeatEvents ev = c.poll(20 * kMs);
  EXPECT_EQ(ev.state_changes, 1);
  EXPECT_EQ(c.nodes()[0].state, NmtState::kOperational);
  EXPECT_EQ(c.nodes()[0].last_ns, 20 * kMs);
  EXPECT_TRUE(c.all_alive());
  EXPECT_FALSE(c.poll(170 * kMs).any()) << "exactly the timeout is not yet lost";
  ev = c.poll(170 * kMs + 1);
  EXPECT_EQ(ev.lost, 1);
  EXPECT_TRUE(c.nodes()[0].lost);
  EXPECT_EQ(c.lost_count(), 1U);
  EXPECT_FALSE(c.all_alive());
  ev = c.poll(270 * kMs);
  EXPECT_EQ(ev.lost, 0) << "reported once";
  EXPECT_EQ(c.nodes()[0].silent_ns, 250 * kMs);
  EXPECT_EQ(c.describe(0),
            "node 5: heartbeat lost: silent for 250 ms (timeout 150 ms), last state operational");
  c.on_frame(rx(frame("705#05")));
  ev = c.poll(280 * kMs);
  EXPECT_EQ(ev.recovered, 1);
  EXPECT_EQ(ev.state_changes, 0);
  EXPECT_FALSE(c.nodes()[0].lost);
  EXPECT_EQ(c.nodes()[0].losses, 1U);
  EXPECT_EQ(c.describe(0),
            "node 5: heartbeat alive, state operational, last heard 0 ms ago (timeout 150 ms)");
}

TEST(HeartbeatConsumer, BootUpIsCountedAndReported) {
  HeartbeatConsumer c;
  c.add(0, 3, 100 * kMs);
  c.on_frame(rx(frame("703#05")));
  c.poll(1 * kMs);
  c.on_frame(rx(frame("703#00")));  // the node reset
  c.on_frame(rx(frame("703#7F")));
  const HeartbeatEvents ev = c.poll(2 * kMs);
  EXPECT_EQ(ev.boot_ups, 1);
  EXPECT_EQ(ev.state_changes, 1);
  EXPECT_EQ(c.nodes()[0].boot_ups, 1U);
  EXPECT_EQ(c.nodes()[0].state, NmtState::kPreOperational);
  EXPECT_EQ(c.nodes()[0].beats, 3U);
  EXPECT_NE(c.describe(0).find("1 boot-up(s)"), std::string::npos);
}

TEST(HeartbeatConsumer, ArmedNodeThatNeverSpeaksIsLost) {
  HeartbeatConsumer c;
  c.add(0, 4, 100 * kMs);
  c.add(0, 6, 100 * kMs);
  c.arm(1000 * kMs);
  c.on_frame(rx(frame("706#7F")));
  c.poll(1050 * kMs);
  EXPECT_EQ(c.poll(1100 * kMs).lost, 0);
  const HeartbeatEvents ev = c.poll(1101 * kMs);
  EXPECT_EQ(ev.lost, 1);
  EXPECT_TRUE(c.find(0, 4)->lost);
  EXPECT_FALSE(c.find(0, 6)->lost);
  EXPECT_EQ(c.describe(0),
            "node 4: heartbeat lost: silent for 101 ms (timeout 100 ms), never heard");
}

TEST(HeartbeatConsumer, IgnoresOtherNodesInterfacesAndEchoes) {
  HeartbeatConsumer c;
  c.add(1, 5, 100 * kMs);
  EXPECT_FALSE(c.on_frame(rx(frame("705#05"), 0))) << "other interface";
  EXPECT_FALSE(c.on_frame(rx(frame("706#05"), 1))) << "other node";
  RxFrame echo = rx(frame("705#05"), 1);
  echo.tx_echo = true;
  EXPECT_FALSE(c.on_frame(echo));
  EXPECT_FALSE(c.on_frame(rx(frame("185#0500"), 1)));
  EXPECT_TRUE(c.on_frame(rx(frame("705#05"), 1)));
  EXPECT_EQ(c.find(0, 5), nullptr);
  ASSERT_NE(c.find(1, 5), nullptr);
  RecordingBus bus(2);
  c.poll(0);
  EXPECT_EQ(c.describe(0, &bus).rfind("node 5 on rec1: heartbeat alive", 0), 0U)
      << c.describe(0, &bus);
}

TEST(HeartbeatConsumer, NotHeardYetText) {
  HeartbeatConsumer c(4);
  c.add(0, 9, 250 * kMs);
  EXPECT_EQ(c.describe(0), "node 9: heartbeat not heard yet (timeout 250 ms)");
  EXPECT_EQ(c.describe(3), "heartbeat: no watched node #3");
}

}  // namespace
}  // namespace ilcan::drivers::canopen
