// CanopenDevice on its own (a minimal application): configure-time checks of the default PDOs,
// the consumer heartbeat entries, the application hooks' order at SYNC.
#include "ilcan/sim/canopen_device.hpp"

#include <gtest/gtest.h>

#include <stdexcept>
#include <string>
#include <vector>

#include "sim_rig.hpp"

namespace ilcan::sim::test {
namespace {

using Frames = std::vector<std::string>;

//! Records the hooks it gets.
class LogApp final : public DeviceApplication {
 public:
  std::vector<std::string> log;
  void reset_application(std::int64_t) noexcept override { log.push_back("reset"); }
  void booted(std::int64_t) noexcept override { log.push_back("booted"); }
  void advance(std::int64_t) noexcept override {}
  std::uint32_t check_write(ObjectId, std::span<const std::uint8_t> v) noexcept override {
    return (!v.empty() && v[0] == 0xEE) ? 0x06090030U : 0U;  // refuses 0xEE
  }
  void written(ObjectId, std::int64_t) noexcept override { log.push_back("written"); }
  bool before_tpdo(std::int64_t) noexcept override {
    log.push_back("before_tpdo");
    return true;
  }
  void after_sync(std::int64_t) noexcept override { log.push_back("after_sync"); }
  void heartbeat_lost(std::uint8_t node, std::int64_t) noexcept override {
    log.push_back("lost " + std::to_string(node));
  }
  void rpdo_timeout(int n, std::int64_t t) noexcept override {
    log.push_back("rpdo " + std::to_string(n));
    rpdo_timeout_ns = t;
  }
  std::int64_t rpdo_timeout_ns = -1;  //!< when the last one was reported [ns]
  void nmt_changed(NmtState s, std::int64_t) noexcept override {
    log.push_back(std::string(drivers::canopen::to_string(s)));
  }
};

DeviceConfig node5() {
  DeviceConfig c;
  c.node_id = 5;
  c.consumer_heartbeats = 2;
  return c;
}

TEST(CanopenDevice, DefaultMappingsAreCheckedAtConfigureTime) {
  Rig rig;
  LogApp app;
  auto& port = rig.port();
  DeviceConfig c = node5();
  c.tpdo[0] = PdoDefault{true, 0, 1, 0, {0x20000010}};
  {
    CanopenDevice d(port, c, app);
    try {
      d.finish_configuration();
      FAIL() << "0x2000 does not exist";
    } catch (const std::invalid_argument& e) {
      const std::string m = e.what();
      EXPECT_NE(m.find("node 5"), std::string::npos) << m;
      EXPECT_NE(m.find("TPDO1 default mapping entry 1 (0x20000010)"), std::string::npos) << m;
    }
  }
  {
    CanopenDevice d(port, c, app);
    d.od().add(ObjectSpec(0x2000, 0, DataType::kUnsigned16, Access::kReadOnly, "x").map());
    EXPECT_NO_THROW(d.finish_configuration());
  }
  c.tpdo[0].mapping = {0x10010008, 0x10010008, 0x10010008, 0x10010008, 0x10010008,
                       0x10010008, 0x10010008, 0x10010008, 0x10010008};
  EXPECT_THROW(CanopenDevice(port, c, app), std::invalid_argument);  // 9 entries
  c.tpdo[0] = PdoDefault{true, 0, 241, 0, {}};
  EXPECT_THROW(CanopenDevice(port, c, app), std::invalid_argument);
  c = node5();
  c.consumer_heartbeats = 0;
  EXPECT_THROW(CanopenDevice(port, c, app), std::invalid_argument);
}

struct Bench {
  Rig rig;
  LogApp app;
  CanopenDevice dev{rig.port(),
                    [] {
                      DeviceConfig c = node5();
                      c.tpdo[0] = PdoDefault{true, 0, 1, 0, {0x10010008}};
                      c.rpdo[0] = PdoDefault{true, 0, 1, 0, {0x20000010}};
                      return c;
                    }(),
                    app};
  ObjectId x =
      dev.od().add(ObjectSpec(0x2000, 0, DataType::kUnsigned16, Access::kReadWrite, "x").map());
  Bench() {
    dev.finish_configuration();
    rig.add(dev);
    rig.run_to(1 * kMs);
    rig.take();
  }
};

TEST(CanopenDevice, HookOrderAtSync) {
  Bench b;
  EXPECT_EQ(b.app.log, (std::vector<std::string>{"reset", "pre-operational", "booted"}));
  b.app.log.clear();
  b.rig.command({"000#0105", "205#3412"});
  b.rig.send("080#");
  b.rig.run_for(1 * kMs);
  EXPECT_EQ(b.rig.take(), Frames{"185#00"});
  EXPECT_EQ(b.app.log,
            (std::vector<std::string>{"operational", "before_tpdo", "written", "after_sync"}));
  EXPECT_EQ(b.dev.od().get(b.x), 0x1234);
  // The application refuses a value: SDO abort, RPDO data dropped.
  EXPECT_EQ(b.rig.request("605#2B002000EE000000"), "585#8000200030000906");
  b.rig.command({"205#EE00", "080#"});
  EXPECT_EQ(b.dev.od().get(b.x), 0x1234);
}

TEST(CanopenDevice, ConsumerHeartbeatEntries) {
  Bench b;
  EXPECT_EQ(b.rig.request("605#2316100164000100"), "585#6016100100000000");  // node 1, 100 ms
  EXPECT_EQ(b.rig.request("605#2316100232000100"), "585#8016100243000406");  // node 1 again
  EXPECT_EQ(b.rig.request("605#2316100232000200"), "585#6016100200000000");  // node 2, 50 ms
  EXPECT_EQ(b.rig.request("605#2316100100000100"), "585#6016100100000000");  // node 1 off
  EXPECT_EQ(b.rig.request("605#2316100232000100"), "585#6016100200000000");  // node 1 is free
}

TEST(CanopenDevice, LostHeartbeatIsReportedOncePerLoss) {
  Bench b;
  b.rig.command({"605#2316100132000200"});  // node 2, 50 ms
  b.app.log.clear();
  b.rig.send("702#05");
  b.rig.run_for(200 * kMs);
  b.rig.send("702#05");
  b.rig.run_for(200 * kMs);
  EXPECT_EQ(b.app.log, (std::vector<std::string>{"lost 2", "lost 2"}));
  EXPECT_EQ(b.dev.stats().heartbeats_lost, 2U);
}

TEST(CanopenDevice, RpdoDeadline) {
  Bench b;
  const auto rpdo_log = [&] {
    std::vector<std::string> out;
    for (const auto& l : b.app.log)
      if (l.rfind("rpdo", 0) == 0) out.push_back(l);
    return out;
  };
  EXPECT_EQ(b.rig.request("605#4000140000000000"), "585#4F00140005000000");  // highest sub 5
  EXPECT_EQ(b.rig.request("605#4000140500000000"), "585#4B00140500000000");  // off by default
  EXPECT_EQ(b.rig.request("605#2B00140514000000"), "585#6000140500000000");  // 20 ms
  EXPECT_EQ(b.rig.request("605#4000140500000000"), "585#4B00140514000000");
  EXPECT_EQ(b.rig.request("605#4000140400000000"), "585#8000140411000906");  // no sub 4
  b.rig.command({"205#3412"});  // pre-operational: ignored, not monitored
  b.rig.run_for(50 * kMs);
  b.rig.command({"000#0105"});
  b.rig.run_for(50 * kMs);
  EXPECT_TRUE(rpdo_log().empty()) << "monitoring starts with the first RPDO in operational";

  std::int64_t t1 = b.rig.net.now_ns();
  b.rig.send("205#3412");  // arrives ~60 us later
  b.rig.run_to(t1 + 20 * kMs);
  EXPECT_TRUE(rpdo_log().empty());
  b.rig.run_to(t1 + 21 * kMs);
  EXPECT_EQ(rpdo_log(), std::vector<std::string>{"rpdo 1"});
  EXPECT_GT(b.app.rpdo_timeout_ns, t1 + 20 * kMs);
  EXPECT_LT(b.app.rpdo_timeout_ns, t1 + 20 * kMs + 200 * kUs);
  b.rig.run_for(100 * kMs);
  EXPECT_EQ(rpdo_log().size(), 1U) << "once per expiry";
  EXPECT_TRUE(b.rig.take().empty()) << "the device sends no EMCY itself";

  // RPDOs within the deadline re-arm it; a too short one is not processed and does not.
  for (int i = 0; i < 10; ++i) {
    t1 = b.rig.net.now_ns();
    b.rig.send("205#3412");
    b.rig.run_for(15 * kMs);
  }
  EXPECT_EQ(rpdo_log().size(), 1U);
  b.rig.send("205#34");
  b.rig.run_to(t1 + 21 * kMs);
  EXPECT_EQ(b.rig.take(), Frames{"085#1082110000000000"});  // EMCY 0x8210: length
  EXPECT_EQ(rpdo_log().size(), 2U) << "expired 20 ms after the last good RPDO";

  // Leaving operational stops it; so does a write to the PDO's objects.
  b.rig.send("205#3412");
  b.rig.run_for(5 * kMs);
  b.rig.command({"000#8005"});
  b.rig.run_for(50 * kMs);
  b.rig.command({"000#0105"});
  b.rig.run_for(50 * kMs);
  b.rig.send("205#3412");
  b.rig.run_for(5 * kMs);
  EXPECT_EQ(b.rig.request("605#2B00140514000000"), "585#6000140500000000");
  b.rig.run_for(50 * kMs);
  EXPECT_EQ(rpdo_log().size(), 2U);
  EXPECT_EQ(b.rig.request("605#2B00140500000000"), "585#6000140500000000");  // off
  b.rig.send("205#3412");
  b.rig.run_for(100 * kMs);
  EXPECT_EQ(rpdo_log().size(), 2U);
  EXPECT_EQ(b.dev.stats().rpdo_timeouts, 2U);
}

}  // namespace
}  // namespace ilcan::sim::test
