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

}  // namespace
}  // namespace ilcan::sim::test
