// CanopenDevice with a backlog of SYNCs (a simulator process that stalled): one SYNC per step,
// the rest kept in the device's batch, each SYNC with the RPDO received before it; the sync
// limit; heartbeat consumers not judged while frames wait.
#include <gtest/gtest.h>

#include <cstdint>
#include <string>
#include <vector>

#include "ilcan/sim/canopen_device.hpp"
#include "sim_rig.hpp"

namespace ilcan::sim::test {
namespace {

//! Counts SYNCs and records the value of 0x2000 applied at each.
class SyncApp final : public DeviceApplication {
 public:
  ObjectDictionary* od = nullptr;
  ObjectId x = kNoObject;
  std::vector<std::int64_t> at_sync;  //!< x after each SYNC's RPDOs were applied
  std::vector<std::string> lost;
  void reset_application(std::int64_t) noexcept override {}
  void advance(std::int64_t) noexcept override {}
  void after_sync(std::int64_t) noexcept override { at_sync.push_back(od->get(x)); }
  void heartbeat_lost(std::uint8_t node, std::int64_t) noexcept override {
    lost.push_back("lost " + std::to_string(node));
  }
};

struct Backlog {
  Rig rig;
  SyncApp app;
  CanopenDevice dev{rig.port(),
                    [] {
                      DeviceConfig c;
                      c.node_id = 5;
                      c.consumer_heartbeats = 1;
                      c.tpdo[0] = PdoDefault{true, 0, 1, 0, {0x10010008}};
                      c.rpdo[0] = PdoDefault{true, 0, 1, 0, {0x20000010}};
                      return c;
                    }(),
                    app};
  Backlog() {
    app.od = &dev.od();
    app.x = dev.od().add(
        ObjectSpec(0x2000, 0, DataType::kUnsigned16, Access::kReadWrite, "x").map());
    dev.finish_configuration();
    rig.add(dev);
    rig.run_to(1 * kMs);
    rig.command({"000#0105"});  // operational
    rig.take();
  }
  //! Puts frames on the bus and lets them arrive without stepping the device (it stalls).
  void queue(std::initializer_list<std::string_view> frames) {
    for (auto f : frames) rig.send(f);
    rig.net.advance_to(rig.net.now_ns() + 2 * kMs);
  }
};

TEST(SyncBacklog, OneSyncPerStepEachWithItsOwnRpdo) {
  Backlog b;
  b.queue({"205#0100", "080#", "205#0200", "080#", "205#0300", "080#", "205#0400"});
  const std::int64_t t = b.rig.net.now_ns();
  const std::uint64_t tpdos = b.dev.stats().tpdos_sent;
  for (int k = 1; k <= 3; ++k) {
    b.dev.step(t);  // the same time: what matters is the order
    ASSERT_EQ(b.app.at_sync.size(), static_cast<std::size_t>(k));
    EXPECT_EQ(b.app.at_sync.back(), k) << "SYNC " << k << " applied another SYNC's RPDO";
    EXPECT_EQ(b.dev.stats().tpdos_sent, tpdos + static_cast<std::uint64_t>(k));
    EXPECT_EQ(b.dev.rx_buffered(), k < 3) << "after SYNC " << k;
  }
  b.dev.step(t);  // nothing left: no SYNC; the last RPDO waits for the next SYNC
  EXPECT_EQ(b.app.at_sync.size(), 3U);
  EXPECT_FALSE(b.dev.rx_buffered());
  b.queue({"080#"});
  b.dev.step(b.rig.net.now_ns());
  EXPECT_EQ(b.app.at_sync, (std::vector<std::int64_t>{1, 2, 3, 4}));
}

TEST(SyncBacklog, MoreThanOneBatchOfFrames) {
  Backlog b;  // 40 frames: more than the device's receive batch (16)
  for (int k = 1; k <= 20; ++k) {
    char rpdo[16];
    std::snprintf(rpdo, sizeof rpdo, "205#%02X00", k);
    b.rig.send(rpdo);
    b.rig.send("080#");
  }
  b.rig.net.advance_to(b.rig.net.now_ns() + 5 * kMs);
  const std::int64_t t = b.rig.net.now_ns();
  for (int k = 1; k <= 25; ++k) b.dev.step(t);
  std::vector<std::int64_t> want;
  for (int k = 1; k <= 20; ++k) want.push_back(k);
  EXPECT_EQ(b.app.at_sync, want);
  EXPECT_EQ(b.dev.stats().rx_frames, 40U + 1U);  // + the NMT start
}

TEST(SyncBacklog, SyncLimitHoldsTheSyncAndWhatFollows) {
  Backlog b;
  b.queue({"205#0100", "080#", "205#0200"});
  const std::uint64_t syncs = b.dev.stats().syncs;
  const std::uint64_t rx = b.dev.stats().rx_frames;
  b.dev.set_sync_limit(syncs);  // no SYNC now
  b.dev.step(b.rig.net.now_ns());
  EXPECT_TRUE(b.app.at_sync.empty());
  EXPECT_EQ(b.dev.stats().rx_frames, rx + 1);  // the RPDO before the SYNC only
  EXPECT_TRUE(b.dev.rx_buffered());
  b.dev.set_sync_limit(syncs + 1);
  b.dev.step(b.rig.net.now_ns());
  EXPECT_EQ(b.app.at_sync, (std::vector<std::int64_t>{1}));
  EXPECT_EQ(b.dev.stats().rx_frames, rx + 3);
  EXPECT_FALSE(b.dev.rx_buffered());
}

TEST(SyncBacklog, HeartbeatBehindTheBacklogIsNotLost) {
  Backlog b;
  b.rig.command({"605#2316100132000200"});  // consumer: node 2, 50 ms
  b.rig.send("702#05");
  b.rig.run_for(10 * kMs);
  // The node stalls 60 ms; a heartbeat of node 2 came in time but waits behind two SYNCs.
  b.rig.send("080#");
  b.rig.send("080#");
  b.rig.send("702#05");
  b.rig.net.advance_to(b.rig.net.now_ns() + 60 * kMs);
  const std::int64_t t = b.rig.net.now_ns();
  b.dev.step(t);
  EXPECT_TRUE(b.dev.rx_buffered());
  EXPECT_TRUE(b.app.lost.empty()) << "judged the consumer before reading the heartbeat";
  b.dev.step(t);
  EXPECT_FALSE(b.dev.rx_buffered());
  EXPECT_TRUE(b.app.lost.empty());
  b.rig.run_for(100 * kMs);  // and a real loss is still seen
  EXPECT_EQ(b.app.lost, (std::vector<std::string>{"lost 2"}));
}

}  // namespace
}  // namespace ilcan::sim::test
