// A master-like run, all in hand-built frames: two drives and the IMU on one bus are reset,
// configured over SDO the way a CiA 402 master boots them, started, enabled through RPDOs and
// driven at 1 kHz; TPDOs, IMU counters and heartbeats are checked, and the whole run is
// repeatable bit for bit.
#include <gtest/gtest.h>

#include <array>
#include <cstdio>
#include <string>
#include <vector>

#include "ilcan/drivers/canopen.hpp"
#include "ilcan/sim/drive_emulator.hpp"
#include "ilcan/sim/imu_node.hpp"
#include "sim_rig.hpp"

namespace ilcan::sim::test {
namespace {

std::string hex_frame(std::uint32_t id, std::initializer_list<unsigned> bytes) {
  std::string s;
  char buf[8];
  std::snprintf(buf, sizeof buf, "%03X#", id);
  s = buf;
  for (unsigned b : bytes) {
    std::snprintf(buf, sizeof buf, "%02X", b & 0xFFU);
    s += buf;
  }
  return s;
}

//! Expedited download of a U8/U16/U32 value to node n (what the master's boot sends).
std::string sdo_write(std::uint8_t n, std::uint16_t index, std::uint8_t sub, std::uint32_t v,
                      int size) {
  const unsigned cmd = 0x23U | (static_cast<unsigned>(4 - size) << 2);
  char buf[32];
  std::snprintf(buf, sizeof buf, "%03X#%02X%02X%02X%02X%02X%02X%02X%02X", 0x600U + n, cmd,
                index & 0xFFU, static_cast<unsigned>(index >> 8), static_cast<unsigned>(sub),
                v & 0xFFU, (v >> 8) & 0xFFU, (v >> 16) & 0xFFU, v >> 24);
  return buf;
}

struct MasterRun {
  std::vector<Heard> heard;                            //!< everything the master heard
  std::array<std::vector<std::int32_t>, 2> positions;  //!< TPDO1 positions of nodes 3, 4
  std::array<std::vector<std::uint16_t>, 2> statuswords;
  std::vector<std::uint16_t> imu_counters;
};

MasterRun master_run() {
  Rig rig;
  DriveConfig d3;
  d3.node_id = 3;
  DriveConfig d4 = d3;
  d4.node_id = 4;
  d4.motor.damping_Nm_s = 5e-3;
  ImuConfig ic;
  ic.node_id = 0x20;
  ImuNode imu(rig.port(), ic);
  DriveEmulator a(rig.port(), d3);
  DriveEmulator b(rig.port(), d4);
  rig.add(a);
  rig.add(b);
  rig.add(imu);
  MasterRun run;
  const auto keep = [&] {
    for (Heard& h : rig.take_heard()) run.heard.push_back(std::move(h));
  };

  rig.run_to(10 * kMs);
  keep();
  rig.command({"000#8100"});  // reset node, all
  rig.run_for(5 * kMs);

  // Boot each drive: PDO mapping per CiA 301, heartbeat, limits, mode, as a master does.
  for (std::uint8_t n : {std::uint8_t{3}, std::uint8_t{4}}) {
    namespace co = drivers::canopen;
    const std::vector<std::string> boot = {
        sdo_write(n, 0x1400, 1, co::kPdoInvalid | co::rpdo_id(1, n), 4),
        sdo_write(n, 0x1600, 0, 0, 1),
        sdo_write(n, 0x1600, 1, 0x60400010, 4),
        sdo_write(n, 0x1600, 2, 0x60710010, 4),
        sdo_write(n, 0x1600, 0, 2, 1),
        sdo_write(n, 0x1400, 2, 1, 1),
        sdo_write(n, 0x1400, 1, co::rpdo_id(1, n), 4),
        sdo_write(n, 0x1800, 1, co::kPdoInvalid | co::tpdo_id(1, n), 4),
        sdo_write(n, 0x1A00, 0, 0, 1),
        sdo_write(n, 0x1A00, 1, 0x60410010, 4),
        sdo_write(n, 0x1A00, 2, 0x60640020, 4),
        sdo_write(n, 0x1A00, 3, 0x60770010, 4),
        sdo_write(n, 0x1A00, 0, 3, 1),
        sdo_write(n, 0x1800, 2, 1, 1),
        sdo_write(n, 0x1800, 1, co::tpdo_id(1, n), 4),
        sdo_write(n, 0x1017, 0, 100, 2),
        sdo_write(n, 0x6072, 0, 1000, 2),
        sdo_write(n, 0x6065, 0, 0xFFFFFFFFU, 4),
        sdo_write(n, 0x605A, 0, 2, 2),
        sdo_write(n, 0x60C2, 1, 1, 1),
        sdo_write(n, 0x60C2, 2, 0xFD, 1),
        sdo_write(n, 0x6060, 0, 10, 1),
    };
    for (const std::string& req : boot) {
      const std::string r = rig.request(req);
      EXPECT_EQ(r.substr(0, 6), hex_frame(0x580U + n, {0x60})) << req << " → " << r;
    }
    EXPECT_EQ(rig.request(hex_frame(0x600U + n, {0x40, 0x61, 0x60, 0, 0, 0, 0, 0})),
              hex_frame(0x580U + n, {0x4F, 0x61, 0x60, 0, 10, 0, 0, 0}));
  }
  for (const std::string& req : {sdo_write(0x20, 0x1017, 0, 100, 2)})
    EXPECT_EQ(rig.request(req), "5A0#6017100000000000");

  rig.command({"000#0100"});  // start all
  // 1 kHz: RPDOs from the statusword of the last TPDO, then SYNC.
  std::array<std::uint16_t, 2> sw{0, 0};
  for (int k = 0; k < 500; ++k) {
    const std::int64_t t0 = rig.net.now_ns();
    for (int i = 0; i < 2; ++i) {
      const auto state = drivers::canopen::decode_statusword(sw[static_cast<std::size_t>(i)]);
      unsigned cw = 0x06;
      if (state == DriveState::kReadyToSwitchOn) cw = 0x07;
      if (state == DriveState::kSwitchedOn || state == DriveState::kOperationEnabled) cw = 0x0F;
      const unsigned torque = state == DriveState::kOperationEnabled ? 100 : 0;  // 10 %
      rig.send(hex_frame(0x203U + static_cast<unsigned>(i), {cw, 0, torque, 0}));
    }
    rig.send("080#");
    rig.run_to(t0 + 1 * kMs);
    for (Heard& h : rig.take_heard()) {
      const CanFrame f = frame(h.text);
      if (f.id == 0x183 || f.id == 0x184) {
        const std::size_t i = f.id - 0x183;
        sw[i] = static_cast<std::uint16_t>(f.data[0] | (f.data[1] << 8));
        run.statuswords[i].push_back(sw[i]);
        run.positions[i].push_back(static_cast<std::int32_t>(
            static_cast<std::uint32_t>(f.data[2]) | (static_cast<std::uint32_t>(f.data[3]) << 8) |
            (static_cast<std::uint32_t>(f.data[4]) << 16) |
            (static_cast<std::uint32_t>(f.data[5]) << 24)));
      }
      if (f.id == 0x1A0)
        run.imu_counters.push_back(static_cast<std::uint16_t>(f.data[6] | (f.data[7] << 8)));
      run.heard.push_back(std::move(h));
    }
  }
  return run;
}

TEST(Lockstep, MasterBootsAndDrivesTwoDrivesAndTheImu) {
  const MasterRun run = master_run();
  for (std::size_t i = 0; i < 2; ++i) {
    ASSERT_EQ(run.statuswords[i].size(), 500U);
    // A TPDO shows the state at its SYNC, the RPDO acts right after it, and the master answers
    // the TPDO in the next cycle: each step shows twice.
    const std::vector<std::uint16_t> first(run.statuswords[i].begin(),
                                           run.statuswords[i].begin() + 6);
    EXPECT_EQ(first, (std::vector<std::uint16_t>{0x0250, 0x0231, 0x0231, 0x0233, 0x0233, 0x1237}));
    EXPECT_EQ(run.statuswords[i].back(), 0x1237);
    for (std::size_t k = 8; k < 500; ++k)
      ASSERT_GT(run.positions[i][k], run.positions[i][k - 1]) << "node " << 3 + i << " cycle " << k;
  }
  EXPECT_GT(run.positions[0].back(), run.positions[1].back()) << "node 4 is damped more";
  ASSERT_EQ(run.imu_counters.size(), 500U);
  for (std::size_t k = 0; k < run.imu_counters.size(); ++k) ASSERT_EQ(run.imu_counters[k], k);
  std::array<std::vector<std::int64_t>, 3> hb;
  for (const Heard& h : run.heard) {
    if (h.text == "703#05") hb[0].push_back(h.t_ns);
    if (h.text == "704#05") hb[1].push_back(h.t_ns);
    if (h.text == "720#05") hb[2].push_back(h.t_ns);
  }
  for (const auto& v : hb) {
    ASSERT_GE(v.size(), 4U);
    for (std::size_t k = 1; k < v.size(); ++k) {
      // 100 ms apart, give or take the frames the bus was carrying when a heartbeat was due.
      EXPECT_NEAR(static_cast<double>(v[k] - v[k - 1]), 100.0 * kMs, 500.0 * kUs);
    }
  }
}

TEST(Lockstep, RepeatableBitForBit) {
  const MasterRun a = master_run();
  const MasterRun b = master_run();
  ASSERT_EQ(a.heard.size(), b.heard.size());
  for (std::size_t k = 0; k < a.heard.size(); ++k) {
    ASSERT_EQ(a.heard[k].t_ns, b.heard[k].t_ns) << k;
    ASSERT_EQ(a.heard[k].text, b.heard[k].text) << k;
  }
}

}  // namespace
}  // namespace ilcan::sim::test
