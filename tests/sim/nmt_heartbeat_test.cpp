// NMT slave, boot-up, heartbeat producer and consumer of the emulated drive in virtual time.
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "drive_bench.hpp"

namespace ilcan::sim::test {
namespace {

std::vector<Heard> only(const std::vector<Heard>& all, const std::string& prefix) {
  std::vector<Heard> out;
  for (const Heard& h : all)
    if (h.text.rfind(prefix, 0) == 0) out.push_back(h);
  return out;
}

TEST(Nmt, BootUpMessageAtPowerOn) {
  DriveBench b(node3(), nullptr, false);
  EXPECT_EQ(b.drive.nmt_state(), NmtState::kUnknown);
  b.rig.run_to(1 * kMs);
  const auto heard = b.rig.take_heard();
  ASSERT_EQ(heard.size(), 1U);
  EXPECT_EQ(heard[0].text, "703#00");
  EXPECT_LT(heard[0].t_ns, 100 * kUs);  // sent at t = 0, one short frame
  EXPECT_EQ(b.drive.nmt_state(), NmtState::kPreOperational);
  EXPECT_EQ(b.drive.state(), DriveState::kSwitchOnDisabled);
}

TEST(Nmt, HeartbeatsAtThePeriodWrittenTo0x1017) {
  DriveBench b;
  b.rig.run_for(500 * kMs);
  EXPECT_TRUE(b.rig.take().empty()) << "0x1017 = 0: no heartbeat";
  EXPECT_EQ(b.rig.request("603#2B17100064000000"), "583#6017100000000000");  // 100 ms
  EXPECT_EQ(b.rig.request("603#4017100000000000"), "583#4B17100064000000");
  b.rig.run_for(1000 * kMs);
  const auto hb = b.rig.take_heard();
  ASSERT_EQ(hb.size(), 10U);
  for (std::size_t i = 0; i < hb.size(); ++i) {
    EXPECT_EQ(hb[i].text, "703#7F");
    if (i > 0) {
      EXPECT_EQ(hb[i].t_ns - hb[i - 1].t_ns, 100 * kMs) << i;
    }
  }
  EXPECT_EQ(b.rig.request("603#2B17100000000000"), "583#6017100000000000");  // off again
  b.rig.run_for(500 * kMs);
  EXPECT_TRUE(b.rig.take().empty());
}

TEST(Nmt, ConfiguredHeartbeatStartsAtBoot) {
  DriveConfig c = node3();
  c.heartbeat_ms = 50;
  DriveBench b(c, nullptr, false);
  b.rig.run_to(201 * kMs);
  const auto heard = b.rig.take_heard();
  ASSERT_EQ(heard.size(), 5U);
  EXPECT_EQ(heard[0].text, "703#00");
  for (std::size_t i = 1; i < heard.size(); ++i) {
    EXPECT_EQ(heard[i].text, "703#7F");
    EXPECT_GE(heard[i].t_ns, static_cast<std::int64_t>(i) * 50 * kMs);
    EXPECT_LT(heard[i].t_ns, static_cast<std::int64_t>(i) * 50 * kMs + 100 * kUs);
  }
}

TEST(Nmt, StatesShowInTheHeartbeat) {
  DriveConfig c = node3();
  c.heartbeat_ms = 10;
  DriveBench b(c);
  const auto state_after = [&](const char* nmt) {
    b.rig.send(nmt);
    b.rig.run_for(15 * kMs);
    const auto got = b.rig.take();
    return got.empty() ? std::string("none") : got.back();
  };
  EXPECT_EQ(state_after("000#0103"), "703#05");
  EXPECT_EQ(b.drive.nmt_state(), NmtState::kOperational);
  EXPECT_EQ(state_after("000#0203"), "703#04");
  EXPECT_EQ(state_after("000#0103"), "703#05");  // stopped → operational
  EXPECT_EQ(state_after("000#8003"), "703#7F");
  EXPECT_EQ(state_after("000#0100"), "703#05");  // node 0: all nodes
  EXPECT_EQ(state_after("000#8004"), "703#05");  // another node's command
  EXPECT_EQ(state_after("000#7703"), "703#05");  // unknown command
  EXPECT_EQ(state_after("000#80"), "703#05");    // not 2 bytes
  EXPECT_EQ(state_after("000#0203"), "703#04");
  EXPECT_EQ(state_after("000#8003"), "703#7F");  // stopped → pre-operational
}

TEST(Nmt, ResetNodeRestoresEveryDefault) {
  DriveBench b;
  b.rig.command({"603#2B17100064000000", "603#2B5A600005000000"});
  b.cw(0x06);
  EXPECT_EQ(b.drive.state(), DriveState::kReadyToSwitchOn);
  b.rig.send("000#8103");
  b.rig.run_for(2 * kMs);
  EXPECT_EQ(b.rig.take(), std::vector<std::string>{"703#00"});
  EXPECT_EQ(b.rig.request("603#4017100000000000"), "583#4B17100000000000");
  EXPECT_EQ(b.rig.request("603#405A600000000000"), "583#4B5A600002000000");
  EXPECT_EQ(b.drive.state(), DriveState::kSwitchOnDisabled);
  EXPECT_EQ(b.drive.nmt_state(), NmtState::kPreOperational);
  b.rig.run_for(300 * kMs);
  EXPECT_TRUE(b.rig.take().empty());
}

TEST(Nmt, ResetCommunicationKeepsTheApplication) {
  DriveBench b;
  // 0x6007 = 0: leaving operational (the reset) takes no action (abort_connection_test.cpp).
  b.rig.command(
      {"603#2B17100064000000", "603#2B5A600005000000", "603#2B07600000000000", "000#0103"});
  b.cw(0x06);
  b.rig.send("000#8203");
  b.rig.run_for(2 * kMs);
  EXPECT_EQ(b.rig.take(), std::vector<std::string>{"703#00"});
  EXPECT_EQ(b.rig.request("603#4017100000000000"), "583#4B17100000000000");  // comm: default
  EXPECT_EQ(b.rig.request("603#405A600000000000"), "583#4B5A600005000000");  // application: kept
  EXPECT_EQ(b.rig.request("603#4007600000000000"), "583#4B07600000000000");
  EXPECT_EQ(b.drive.state(), DriveState::kReadyToSwitchOn);
  EXPECT_EQ(b.drive.nmt_state(), NmtState::kPreOperational);
}

TEST(Nmt, PdosOnlyInOperational) {
  DriveBench b;
  b.rig.send("080#");
  b.rig.run_for(2 * kMs);
  EXPECT_TRUE(b.rig.take().empty()) << "pre-operational: no TPDO";
  b.rig.command({"203#0600", "080#"});  // an RPDO in pre-operational is ignored
  EXPECT_EQ(b.drive.state(), DriveState::kSwitchOnDisabled);
  b.start();
  b.rig.send("080#");
  b.rig.run_for(2 * kMs);
  EXPECT_EQ(b.rig.take(), std::vector<std::string>{"183#5002000000000000"});
  EXPECT_EQ(b.drive.state(), DriveState::kSwitchOnDisabled) << "nothing pending from pre-op";
  b.rig.command({"000#0203"});
  b.rig.send("080#");
  b.rig.run_for(2 * kMs);
  EXPECT_TRUE(b.rig.take().empty()) << "stopped: no TPDO";
  b.rig.command({"203#0600", "000#0103"});
  b.rig.command({"080#"});
  EXPECT_EQ(b.drive.state(), DriveState::kSwitchOnDisabled) << "stopped: RPDO ignored";
}

TEST(Nmt, SilentHeartbeatAndMuteNode) {
  DriveConfig c = node3();
  c.heartbeat_ms = 10;
  DriveBench b(c);
  b.rig.run_for(50 * kMs);
  EXPECT_EQ(only(b.rig.take_heard(), "703#").size(), 5U);
  b.drive.comm_faults().heartbeat_silent = true;
  b.rig.run_for(50 * kMs);
  EXPECT_TRUE(b.rig.take().empty());
  EXPECT_EQ(b.rig.request("603#4017100000000000"), "583#4B1710000A000000");  // SDO still works
  b.drive.comm_faults().heartbeat_silent = false;
  b.drive.comm_faults().mute = true;
  b.rig.send("603#4017100000000000");
  b.rig.run_for(50 * kMs);
  EXPECT_TRUE(b.rig.take().empty());
  b.drive.comm_faults().mute = false;
  b.rig.run_for(50 * kMs);
  const auto back = only(b.rig.take_heard(), "703#");
  ASSERT_EQ(back.size(), 5U);
  EXPECT_EQ(back[1].t_ns - back[0].t_ns, 10 * kMs);
}

TEST(Nmt, PowerCycleBootsAgainWithDefaults) {
  DriveBench b;
  b.rig.command({"603#2B17100064000000"});
  b.drive.set_power(false);
  EXPECT_EQ(b.rig.request("603#4017100000000000"), "<0 frames:>");
  b.rig.run_for(300 * kMs);
  EXPECT_TRUE(b.rig.take().empty());
  b.drive.set_power(true);
  b.rig.run_for(2 * kMs);
  EXPECT_EQ(b.rig.take(), std::vector<std::string>{"703#00"});
  EXPECT_EQ(b.rig.request("603#4017100000000000"), "583#4B17100000000000");
  EXPECT_EQ(b.drive.device().stats().boots, 2U);
}

void enable_cst(DriveBench& b) {
  b.rig.command({"603#2F6060000A000000"});
  b.cw(0x06);
  b.cw(0x07);
  b.cw(0x0F);
  ASSERT_EQ(b.drive.state(), DriveState::kOperationEnabled);
}

TEST(HeartbeatConsumer, LostMasterHeartbeatFaultsTheDrive) {
  DriveBench b;
  // 0x1016:01 = node 1, 100 ms.
  EXPECT_EQ(b.rig.request("603#2316100164000100"), "583#6016100100000000");
  enable_cst(b);
  b.rig.run_for(500 * kMs);
  EXPECT_EQ(b.drive.state(), DriveState::kOperationEnabled) << "monitoring waits for a heartbeat";
  std::int64_t last = 0;
  for (int i = 0; i < 6; ++i) {
    b.rig.send("701#05");
    last = b.rig.net.now_ns();
    b.rig.run_for(80 * kMs);
  }
  EXPECT_EQ(b.drive.state(), DriveState::kOperationEnabled);
  EXPECT_TRUE(b.rig.take().empty());
  b.rig.run_for(100 * kMs);
  const auto heard = b.rig.take_heard();
  ASSERT_EQ(heard.size(), 1U);
  EXPECT_EQ(heard[0].text, "083#3081110000000000");  // EMCY 0x8130, register 0x11
  // The last heartbeat arrived ~55 us after `last`; 100 ms later the drive reported.
  EXPECT_GT(heard[0].t_ns, last + 100 * kMs);
  EXPECT_LT(heard[0].t_ns, last + 100 * kMs + 300 * kUs);
  EXPECT_EQ(b.drive.state(), DriveState::kFault);
  EXPECT_EQ(b.drive.error_code(), 0x8130);
  EXPECT_EQ(b.drive.device().stats().heartbeats_lost, 1U);
}

TEST(HeartbeatConsumer, AbortConnectionOptionQuickStop) {
  DriveBench b;
  b.rig.command({"603#2316100164000100", "603#2B07600003000000"});  // 0x6007 = 3
  enable_cst(b);
  b.rig.send("701#05");
  b.rig.run_for(150 * kMs);
  EXPECT_EQ(b.rig.take(), std::vector<std::string>{"083#3081110000000000"});
  EXPECT_EQ(b.drive.state(), DriveState::kSwitchOnDisabled)
      << "quick stop of a motor at rest ends at once (option 2)";
  EXPECT_EQ(b.drive.last_transition(), 12);
  EXPECT_EQ(b.drive.error_code(), 0);
}

TEST(HeartbeatConsumer, EntryChecks) {
  DriveBench b;
  EXPECT_EQ(b.rig.request("603#2316100164000000"), "583#8016100143000406");  // node 0
  EXPECT_EQ(b.rig.request("603#2316100164008000"), "583#8016100143000406");  // node 128
  EXPECT_EQ(b.rig.request("603#2316100164000101"), "583#8016100130000906");  // bits 24..31
  EXPECT_EQ(b.rig.request("603#2316100100000000"), "583#6016100100000000");  // time 0: off
  EXPECT_EQ(b.rig.request("603#2316100200000000"), "583#8016100211000906");  // one entry only
  EXPECT_EQ(b.rig.request("603#2F16100002000000"), "583#8016100002000106");  // sub 0 const
}

}  // namespace
}  // namespace ilcan::sim::test
