// Boot of CiA 402 drives and the IMU node over SDO against scripted nodes on a SimNetwork: the
// exact SDO write sequence, fault at boot (reset once, or an error naming node, statusword,
// error code and EMCY), mode verification, resets with boot-up, configuration checks, and the
// whole bring-up: boot, NMT start, enable through the CiA 402 master in cyclic PDO exchange,
// heartbeat supervision.
#include "ilcan/drivers/canopen_boot.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <functional>
#include <map>
#include <string>
#include <vector>

#include "canopen_test_support.hpp"
#include "ilcan/drivers/cia402.hpp"
#include "ilcan/drivers/heartbeat.hpp"
#include "ilcan/drivers/nmt.hpp"
#include "ilcan/drivers/pdo.hpp"
#include "ilcan/drivers/sim_bus.hpp"

namespace ilcan::drivers::canopen {
namespace {

using test_support::Device;
using test_support::key;
using test_support::ScriptedNode;
using namespace test_support::sw402;

using Bytes = std::vector<std::uint8_t>;
Bytes u8(std::uint8_t v) { return {v}; }
Bytes u16(std::uint16_t v) {
  return {static_cast<std::uint8_t>(v), static_cast<std::uint8_t>(v >> 8)};
}
Bytes u32(std::uint32_t v) {
  return {static_cast<std::uint8_t>(v), static_cast<std::uint8_t>(v >> 8),
          static_cast<std::uint8_t>(v >> 16), static_cast<std::uint8_t>(v >> 24)};
}
using Write = std::pair<std::uint32_t, Bytes>;

//! A scripted CiA 402 drive: object dictionary with PDO objects, the 402 device model behind
//! 0x6040/0x6041, mode display following 0x6060, and (when operational) synchronous PDOs: the
//! RPDO1 received takes effect at the next SYNC, TPDO1 goes out after every SYNC.
struct ScriptedDrive {
  ScriptedDrive(SimNetwork& net, std::size_t bus, std::uint8_t node_id)
      : node(net, bus, node_id), id(node_id) {
    auto& n = node;
    n.set_value<std::uint32_t>(kDeviceType, 0, 0x00020192);  // CiA 402 servo drive
    n.set_value<std::uint16_t>(kStatusword, 0, dev.sw);
    n.set_value<std::uint16_t>(kControlword, 0, 0);
    n.set_value<std::uint16_t>(kErrorCode, 0, 0);
    n.set_value<std::int8_t>(kModesOfOperationDisplay, 0, 0);
    n.set_value<std::uint32_t>(kRatedTorque, 0, 2500);
    n.set_value<std::uint16_t>(kProducerHeartbeat, 0, 0);
    // Shipped PDO state: RPDO1/TPDO1 valid, RPDO2 not valid, RPDO3 absent, RPDO4 valid,
    // TPDO2 valid (to be disabled), TPDO3 not valid, TPDO4 absent.
    n.set_value<std::uint32_t>(0x1400, 1, rpdo_id(1, id));
    n.set_value<std::uint32_t>(0x1401, 1, kPdoInvalid | rpdo_id(2, id));
    n.set_value<std::uint32_t>(0x1403, 1, rpdo_id(4, id));
    n.set_value<std::uint32_t>(0x1800, 1, tpdo_id(1, id));
    n.set_value<std::uint32_t>(0x1801, 1, tpdo_id(2, id));
    n.set_value<std::uint32_t>(0x1802, 1, kPdoInvalid | tpdo_id(3, id));
    n.on_write = [this](std::uint32_t k, const Bytes& d) { written(k, d); };
    n.on_other = [this](const RxFrame& r, std::int64_t) { other(r.frame); };
  }

  void written(std::uint32_t k, const Bytes& d) {
    if (k == key(kControlword, 0) && d.size() == 2) {
      if (!ignore_fault_reset || (d[0] & 0x80) == 0)
        apply(static_cast<std::uint16_t>(d[0] | d[1] << 8));
    } else if (k == key(kModesOfOperation, 0) && d.size() == 1 && follow_mode) {
      node.set(kModesOfOperationDisplay, 0, d);
    }
  }
  void apply(std::uint16_t cw) {
    dev.apply(cw);
    node.set_value<std::uint16_t>(kStatusword, 0, dev.sw);
  }
  bool pdo_valid(std::uint16_t comm) const {
    auto it = node.od.find(key(comm, 1));
    return it != node.od.end() && (node.value(comm, 1) & kPdoInvalid) == 0;
  }
  void other(const CanFrame& f) {
    if (node.nmt_state != NmtState::kOperational) return;
    DriveRpdo1 r;
    if (f.id == rpdo_id(1, id) && pdo_valid(0x1400) && decode_drive_rpdo1(f, r) == PdoStatus::kOk) {
      pending_cw = r.controlword;
      ++rpdos;
    } else if (is_sync(f)) {
      ++syncs;
      if (pending_cw) apply(*pending_cw);
      pending_cw.reset();
      if (pdo_valid(0x1800)) node.send(encode_drive_tpdo1(id, {dev.sw, position += 10, 0}));
    }
  }

  ScriptedNode node;
  std::uint8_t id;
  Device dev;
  bool follow_mode = true;
  bool ignore_fault_reset = false;
  std::optional<std::uint16_t> pending_cw;
  std::int32_t position = 0;
  int rpdos = 0;
  int syncs = 0;
};

struct Bench {
  SimNetwork net{11};
  std::size_t bus = net.add_bus({"sim0", {1'000'000, 0}, 0.0, 0.0});
  SimPort& master = net.attach([&] {
    SimPortConfig c;
    c.buses = {bus};
    c.tx_capacity = 32;
    return c;
  }());
  std::vector<std::unique_ptr<ScriptedDrive>> drives;
  std::vector<std::unique_ptr<ScriptedNode>> nodes;
  HeartbeatConsumer hb;
  SdoRunner runner{master, sim_clock(net, [this](std::int64_t t) { step(t); }),
                   [this](const RxFrame& r) { hb.on_frame(r); }};

  ScriptedDrive& add_drive(std::uint8_t id) {
    drives.push_back(std::make_unique<ScriptedDrive>(net, bus, id));
    return *drives.back();
  }
  ScriptedNode& add_node(std::uint8_t id) {
    nodes.push_back(std::make_unique<ScriptedNode>(net, bus, id));
    return *nodes.back();
  }
  std::function<void(std::int64_t)> extra_step;
  void step(std::int64_t t) {
    for (auto& d : drives) d->node.step(t);
    for (auto& n : nodes) n->step(t);
    if (extra_step) extra_step(t);
  }
};

std::vector<Write> expected_drive_writes(std::uint8_t n) {
  return {
      // RPDO1: disable, count 0, entries, count, type, enable
      {key(0x1400, 1), u32(0x80000200U + n)},
      {key(0x1600, 0), u8(0)},
      {key(0x1600, 1), u32(0x60400010)},
      {key(0x1600, 2), u32(0x60710010)},
      {key(0x1600, 0), u8(2)},
      {key(0x1400, 2), u8(1)},
      {key(0x1400, 1), u32(0x200U + n)},
      // TPDO1
      {key(0x1800, 1), u32(0x80000180U + n)},
      {key(0x1A00, 0), u8(0)},
      {key(0x1A00, 1), u32(0x60410010)},
      {key(0x1A00, 2), u32(0x60640020)},
      {key(0x1A00, 3), u32(0x60770010)},
      {key(0x1A00, 0), u8(3)},
      {key(0x1800, 2), u8(1)},
      {key(0x1800, 1), u32(0x180U + n)},
      // unused PDOs: RPDO2 already off, RPDO3 absent, RPDO4 on → off; TPDO2 on → off,
      // TPDO3 already off, TPDO4 absent
      {key(0x1403, 1), u32(0x80000500U + n)},
      {key(0x1801, 1), u32(0x80000280U + n)},
      // heartbeat, limits, mode
      {key(0x1017, 0), u16(100)},
      {key(0x6072, 0), u16(1500)},
      {key(0x6065, 0), u32(20000)},
      {key(0x605A, 0), u16(2)},
      {key(0x6060, 0), u8(10)},
  };
}

DriveBootConfig drive_config(std::uint8_t node) {
  DriveBootConfig c;
  c.node = node;
  c.heartbeat_ms = 100;
  c.max_torque_permille = 1500;
  c.following_error_window = 20000;
  c.quick_stop_option = 2;
  return c;
}

TEST(BootDrive, WritesTheExactSdoSequence) {
  Bench b;
  ScriptedDrive& d = b.add_drive(3);
  const DriveBootInfo info = boot_drive(b.runner, drive_config(3));
  ASSERT_EQ(d.node.nmt_log.size(), 1U);
  EXPECT_EQ(d.node.nmt_log[0].command, NmtCommand::kPreOperational);
  EXPECT_EQ(d.node.nmt_log[0].node, 3);
  EXPECT_EQ(d.node.writes, expected_drive_writes(3));
  EXPECT_EQ(info.rated_torque_mNm, 2500U);
  EXPECT_EQ(info.mode_display, 10);
  EXPECT_EQ(info.statusword, kSwSod);
  EXPECT_FALSE(info.fault_was_reset);
  EXPECT_FALSE(info.last_emcy.has_value());
  EXPECT_TRUE(d.node.aborts_received.empty());
  EXPECT_LT(b.net.now_ns(), 50'000'000) << "boot of one drive is a few dozen SDO transfers";
}

TEST(BootDrive, VelocityTpdoAndInterpolationPeriod) {
  Bench b;
  ScriptedDrive& d = b.add_drive(4);
  DriveBootConfig c = drive_config(4);
  c.velocity_tpdo = true;
  c.interpolation_period_us = 1000;
  c.transmission_type = 2;  // every second SYNC
  boot_drive(b.runner, c);
  const std::vector<Write> tpdo2{{key(0x1801, 1), u32(0x80000284)}, {key(0x1A01, 0), u8(0)},
                                 {key(0x1A01, 1), u32(0x606C0020)}, {key(0x1A01, 0), u8(1)},
                                 {key(0x1801, 2), u8(2)},           {key(0x1801, 1), u32(0x284)}};
  auto& w = d.node.writes;
  auto it = std::search(w.begin(), w.end(), tpdo2.begin(), tpdo2.end());
  EXPECT_NE(it, w.end()) << "TPDO2 mapping sequence";
  EXPECT_EQ(d.node.value(0x1400, 2), 2U);
  EXPECT_EQ(d.node.value(0x1800, 2), 2U);
  EXPECT_EQ(d.node.od.at(key(0x60C2, 1)), u8(1));
  EXPECT_EQ(d.node.od.at(key(0x60C2, 2)), u8(0xFD));  // 1 x 10^-3 s
  EXPECT_EQ(d.node.value(0x1801, 1), 0x284U) << "TPDO2 used, so left enabled";
}

TEST(BootDrive, DriveInFaultIsResetOnce) {
  Bench b;
  ScriptedDrive& d = b.add_drive(3);
  d.dev.sw = kSwFault;
  d.node.set_value<std::uint16_t>(kStatusword, 0, kSwFault);
  d.node.set_value<std::uint16_t>(kErrorCode, 0, 0x2310);
  d.node.send(encode_emcy({3, 0x2310, 0x03, {0, 0, 0, 0, 0}}));
  const DriveBootInfo info = boot_drive(b.runner, drive_config(3));
  EXPECT_TRUE(info.fault_was_reset);
  EXPECT_EQ(info.fault_statusword, kSwFault);
  EXPECT_EQ(info.fault_error_code, 0x2310);
  EXPECT_EQ(info.statusword, kSwSod);
  ASSERT_FALSE(info.notes.empty());
  EXPECT_NE(info.notes[0].find("drive was in fault at boot"), std::string::npos) << info.notes[0];
  EXPECT_NE(info.notes[0].find("0x2310"), std::string::npos) << info.notes[0];
  ASSERT_TRUE(info.last_emcy.has_value());
  EXPECT_EQ(info.last_emcy->code, 0x2310);
  ASSERT_GE(d.node.writes.size(), 3U);
  // The rising edge of bit 7, then the controlword left at 0.
  EXPECT_EQ(d.node.writes[0], (Write{key(0x6040, 0), u16(0x0000)}));
  EXPECT_EQ(d.node.writes[1], (Write{key(0x6040, 0), u16(0x0080)}));
  EXPECT_EQ(d.node.writes[2], (Write{key(0x6040, 0), u16(0x0000)}));
  const std::vector<Write> rest(d.node.writes.begin() + 3, d.node.writes.end());
  EXPECT_EQ(rest, expected_drive_writes(3));
}

TEST(BootDrive, PersistentFaultNamesNodeStatuswordErrorCodeAndEmcy) {
  Bench b;
  ScriptedDrive& d = b.add_drive(3);
  d.dev.sw = kSwFault;
  d.ignore_fault_reset = true;
  d.node.set_value<std::uint16_t>(kStatusword, 0, kSwFault);
  d.node.set_value<std::uint16_t>(kErrorCode, 0, 0x2310);
  d.node.send(encode_emcy({3, 0x2310, 0x03, {1, 2, 3, 4, 5}}));
  try {
    boot_drive(b.runner, drive_config(3));
    FAIL() << "no exception";
  } catch (const BootError& e) {
    EXPECT_EQ(e.node(), 3);
    EXPECT_STREQ(e.what(),
                 "node 3: drive in fault at boot, statusword 0x0218 (fault), error code 0x603F = "
                 "0x2310 over-current (continuous, device output side); one fault reset "
                 "(controlword 0x0000 then 0x0080) did not clear it within 200 ms, statusword "
                 "0x0218 (fault); last EMCY: node 3: EMCY 0x2310 over-current (continuous, device "
                 "output side), error register 0x03 (generic, current), vendor 01 02 03 04 05");
  }
  int resets = 0;
  for (const auto& w : d.node.writes) resets += w == Write{key(0x6040, 0), u16(0x0080)};
  EXPECT_EQ(resets, 1) << "one fault-reset attempt";
}

TEST(BootDrive, FaultWithoutErrorCodeObjectOrEmcy) {
  Bench b;
  ScriptedDrive& d = b.add_drive(3);
  d.dev.sw = kSwFault;
  d.ignore_fault_reset = true;
  d.node.set_value<std::uint16_t>(kStatusword, 0, kSwFault);
  d.node.od.erase(key(kErrorCode, 0));
  DriveBootConfig c = drive_config(3);
  c.fault_reset_timeout_ns = 20'000'000;
  try {
    boot_drive(b.runner, c);
    FAIL() << "no exception";
  } catch (const BootError& e) {
    EXPECT_STREQ(e.what(),
                 "node 3: drive in fault at boot, statusword 0x0218 (fault); one fault reset "
                 "(controlword 0x0000 then 0x0080) did not clear it within 20 ms, statusword "
                 "0x0218 (fault); no EMCY received");
  }
}

TEST(BootDrive, ModeDisplayMismatchNamesExpectedAndFound) {
  Bench b;
  ScriptedDrive& d = b.add_drive(3);
  d.follow_mode = false;
  d.node.set_value<std::int8_t>(kModesOfOperationDisplay, 0, 8);
  try {
    boot_drive(b.runner, drive_config(3));
    FAIL() << "no exception";
  } catch (const BootError& e) {
    EXPECT_STREQ(e.what(),
                 "node 3: mode of operation display 0x6061:00 is 8 after writing 10 to 0x6060:00 "
                 "and waiting 50 ms (mode_verify_timeout_ns); expected 10 (cyclic synchronous "
                 "torque), found 8");
  }
}

TEST(BootDrive, ModeDisplayMayLagTheWrite) {
  Bench b;
  ScriptedDrive& d = b.add_drive(3);
  d.follow_mode = false;
  std::int64_t written_at = -1;
  d.node.on_write = [&](std::uint32_t k, const Bytes& bytes) {
    d.written(k, bytes);
    if (k == key(kModesOfOperation, 0)) written_at = b.net.now_ns();
  };
  // The display follows 5 ms after the write (boot waits up to mode_verify_timeout_ns = 50 ms).
  b.extra_step = [&](std::int64_t t) {
    if (written_at >= 0 && t - written_at >= 5'000'000)
      d.node.set_value<std::int8_t>(kModesOfOperationDisplay, 0, 10);
  };
  const DriveBootInfo info = boot_drive(b.runner, drive_config(3));
  EXPECT_EQ(info.mode_display, 10);
}

TEST(BootDrive, RatedTorqueZeroIsAnError) {
  Bench b;
  ScriptedDrive& d = b.add_drive(3);
  d.node.set_value<std::uint32_t>(kRatedTorque, 0, 0);
  try {
    boot_drive(b.runner, drive_config(3));
    FAIL() << "no exception";
  } catch (const BootError& e) {
    EXPECT_STREQ(e.what(),
                 "node 3: rated torque 0x6076:00 is 0 mNm; expected > 0 (the torque scale)");
  }
}

TEST(BootDrive, DeviceAbortOnALimitNamesTheObject) {
  Bench b;
  ScriptedDrive& d = b.add_drive(3);
  d.node.abort_write[key(kMaxTorque, 0)] = kAbortValueHigh;
  try {
    boot_drive(b.runner, drive_config(3));
    FAIL() << "no exception";
  } catch (const SdoTransferError& e) {
    EXPECT_STREQ(e.what(),
                 "node 3: SDO download 0x6072:00 aborted by the device: 0x06090031 value of "
                 "parameter written too high (download only)");
  }
}

TEST(BootDrive, DeviceOfAnotherProfileIsRefused) {
  Bench b;
  ScriptedDrive& d = b.add_drive(3);
  d.node.set_value<std::uint32_t>(kDeviceType, 0, 0x00000191);  // CiA 401 I/O module
  try {
    boot_drive(b.runner, drive_config(3));
    FAIL() << "no exception";
  } catch (const BootError& e) {
    EXPECT_STREQ(e.what(),
                 "node 3: device type 0x1000:00 is 0x00000191 (profile 401); expected profile 402 "
                 "(CiA 402 drive) in bits 0..15");
  }
  EXPECT_TRUE(d.node.writes.empty()) << "nothing written to a device that is not a drive";
}

TEST(BootDrive, SilentDriveTimesOut) {
  Bench b;
  ScriptedDrive& d = b.add_drive(3);
  d.node.silent = true;
  try {
    boot_drive(b.runner, drive_config(3));
    FAIL() << "no exception";
  } catch (const SdoTransferError& e) {
    // Two retries (DriveBootConfig::sdo_retries), then the error.
    EXPECT_STREQ(e.what(),
                 "node 3: SDO upload 0x1000:00 timed out after 100 ms (no response); 3 attempts");
  }
}

TEST(BootDrive, ResetCommunicationWaitsForBootUp) {
  Bench b;
  ScriptedDrive& d = b.add_drive(3);
  b.hb.add(0, 3, 1'000'000'000);
  DriveBootConfig c = drive_config(3);
  c.reset = BootReset::kResetCommunication;
  boot_drive(b.runner, c);
  ASSERT_FALSE(d.node.nmt_log.empty());
  EXPECT_EQ(d.node.nmt_log[0].command, NmtCommand::kResetCommunication);
  EXPECT_EQ(d.node.writes, expected_drive_writes(3));
  // The boot-up message reached the runner's observer (the heartbeat consumer) too.
  b.hb.poll(b.net.now_ns());
  EXPECT_EQ(b.hb.find(0, 3)->boot_ups, 1U);
}

TEST(BootDrive, NoBootUpIsAnError) {
  Bench b;
  ScriptedDrive& d = b.add_drive(3);
  d.node.boot_up_on_reset = false;
  DriveBootConfig c = drive_config(3);
  c.reset = BootReset::kResetNode;
  c.boot_up_timeout_ns = 50'000'000;
  try {
    boot_drive(b.runner, c);
    FAIL() << "no exception";
  } catch (const BootError& e) {
    EXPECT_STREQ(e.what(),
                 "node 3: no boot-up message (0x703#00) within 50 ms after NMT reset node");
  }
}

TEST(BootDrive, ConfigurationIsChecked) {
  Bench b;
  b.add_drive(3);
  DriveBootConfig c = drive_config(0);
  EXPECT_THROW(boot_drive(b.runner, c), std::invalid_argument);
  c = drive_config(3);
  c.iface = 1;
  EXPECT_THROW(boot_drive(b.runner, c), std::invalid_argument);
  c = drive_config(3);
  c.max_torque_permille = 0;
  EXPECT_THROW(boot_drive(b.runner, c), std::invalid_argument);
  c = drive_config(3);
  c.interpolation_period_us = 257;
  EXPECT_THROW(boot_drive(b.runner, c), std::invalid_argument);
  c = drive_config(3);
  c.sdo_timeout_ns = 0;
  EXPECT_THROW(boot_drive(b.runner, c), std::invalid_argument);
  EXPECT_TRUE(b.drives[0]->node.requests.empty()) << "checked before anything is sent";
  PdoConfig p{true, 5, kDriveTpdo1Mapping, 1, 0};
  EXPECT_THROW(configure_pdo(b.runner, 0, 3, p), std::invalid_argument) << "PDO 5 needs a COB-ID";
  p = PdoConfig{true, 1, PdoMapping{{1, 1, 0, false}}, 1, 0};
  EXPECT_THROW(configure_pdo(b.runner, 0, 3, p), std::invalid_argument);
}

TEST(BootDrive, InterpolationPeriodEncoding) {
  using P = std::pair<std::uint8_t, std::int8_t>;
  EXPECT_EQ(interpolation_period(1000), (P{1, -3}));
  EXPECT_EQ(interpolation_period(500), (P{5, -4}));
  EXPECT_EQ(interpolation_period(250), (P{25, -5}));
  EXPECT_EQ(interpolation_period(125), (P{125, -6}));
  EXPECT_EQ(interpolation_period(2000), (P{2, -3}));
  EXPECT_EQ(interpolation_period(1'000'000), (P{1, 0}));
  EXPECT_THROW((void)interpolation_period(0), std::invalid_argument);
  EXPECT_THROW((void)interpolation_period(257), std::invalid_argument);
  EXPECT_THROW((void)interpolation_period(2570), std::invalid_argument);
}

TEST(BootImu, WritesMappingAndHeartbeat) {
  Bench b;
  ScriptedNode& imu = b.add_node(20);
  imu.set_value<std::uint32_t>(0x1800, 1, tpdo_id(1, 20));
  imu.set_value<std::uint32_t>(0x1801, 1, tpdo_id(2, 20));
  imu.set_value<std::uint32_t>(0x1802, 1, tpdo_id(3, 20));
  ImuBootConfig c;
  c.node = 20;
  c.heartbeat_ms = 50;
  boot_imu(b.runner, c);
  const std::vector<Write> want{
      {key(0x1800, 1), u32(0x80000194)}, {key(0x1A00, 0), u8(0)},
      {key(0x1A00, 1), u32(0x21000110)}, {key(0x1A00, 2), u32(0x21000210)},
      {key(0x1A00, 3), u32(0x21000310)}, {key(0x1A00, 4), u32(0x21020010)},
      {key(0x1A00, 0), u8(4)},           {key(0x1800, 2), u8(1)},
      {key(0x1800, 1), u32(0x194)},      {key(0x1801, 1), u32(0x80000294)},
      {key(0x1A01, 0), u8(0)},           {key(0x1A01, 1), u32(0x21010110)},
      {key(0x1A01, 2), u32(0x21010210)}, {key(0x1A01, 3), u32(0x21010310)},
      {key(0x1A01, 4), u32(0x21020010)}, {key(0x1A01, 0), u8(4)},
      {key(0x1801, 2), u8(1)},           {key(0x1801, 1), u32(0x294)},
      {key(0x1802, 1), u32(0x80000394)}, {key(0x1017, 0), u16(50)},
  };
  EXPECT_EQ(imu.writes, want);
}

// The whole bring-up on one bus: two drives and the IMU booted over SDO, NMT start to all,
// then the cyclic exchange (TPDOs in, CiA 402 master, RPDOs out, SYNC) enables both drives;
// the heartbeat consumer sees everybody and then notices a drive going silent.
TEST(BringUp, BootStartEnableAndSupervise) {
  Bench b;
  ScriptedDrive& d1 = b.add_drive(1);
  ScriptedDrive& d2 = b.add_drive(2);
  ScriptedNode& imu = b.add_node(20);
  imu.set_value<std::uint32_t>(0x1800, 1, tpdo_id(1, 20));  // the master reads the COB-IDs
  imu.set_value<std::uint32_t>(0x1801, 1, tpdo_id(2, 20));
  std::uint16_t imu_counter = 0;
  imu.on_other = [&](const RxFrame& r, std::int64_t) {
    if (imu.nmt_state != NmtState::kOperational || !is_sync(r.frame)) return;
    imu.send(encode_imu_tpdo(1, 20, {{0, 0, 1000}, imu_counter}));
    imu.send(encode_imu_tpdo(2, 20, {{1, 2, 3}, imu_counter}));
    ++imu_counter;
  };
  b.hb.add(0, 1, 250'000'000);
  b.hb.add(0, 2, 250'000'000);
  b.hb.add(0, 20, 250'000'000);

  for (std::uint8_t n : {std::uint8_t{1}, std::uint8_t{2}}) boot_drive(b.runner, drive_config(n));
  ImuBootConfig ic;
  ic.node = 20;
  boot_imu(b.runner, ic);
  b.runner.send_nmt(0, NmtCommand::kStart, kNmtAllNodes);
  b.hb.arm(b.net.now_ns());

  // Cyclic part, 1 kHz: what ilcan-rt does each period (here on the sim's virtual clock).
  std::array<Cia402Master, 2> m{};
  for (auto& x : m) x.enable();
  std::array<std::uint16_t, 2> sw{0, 0};
  SyncProducer sync;
  std::vector<std::uint16_t> imu_seen;
  std::array<RxFrame, 64> rxbuf{};
  int enabled_at = -1;
  for (int cycle = 0; cycle < 400; ++cycle) {
    for (std::size_t n; (n = b.master.receive(rxbuf)) > 0;) {
      for (std::size_t i = 0; i < n; ++i) {
        const CanFrame& f = rxbuf[i].frame;
        b.hb.on_frame(rxbuf[i]);
        DriveTpdo1 t;
        ImuTpdo a;
        if (f.id == tpdo_id(1, 1) && decode_drive_tpdo1(f, t) == PdoStatus::kOk)
          sw[0] = t.statusword;
        if (f.id == tpdo_id(1, 2) && decode_drive_tpdo1(f, t) == PdoStatus::kOk)
          sw[1] = t.statusword;
        if (f.id == tpdo_id(1, 20) && decode_imu_tpdo(f, a) == PdoStatus::kOk)
          imu_seen.push_back(a.counter);
      }
    }
    const HeartbeatEvents ev = b.hb.poll(b.net.now_ns());
    ASSERT_EQ(ev.lost, 0) << "cycle " << cycle;
    std::array<CanFrame, 3> out{};
    for (std::size_t j = 0; j < 2; ++j)
      out[j] = encode_drive_rpdo1(static_cast<std::uint8_t>(j + 1), {m[j].step(sw[j]), 0});
    out[2] = sync.next();
    ASSERT_EQ(b.master.send(0, out).status, BusStatus::kOk);
    if (enabled_at < 0 && m[0].target_reached() && m[1].target_reached()) enabled_at = cycle;
    const std::int64_t next = b.net.now_ns() + 1'000'000;
    while (b.net.now_ns() < next) b.runner.clock().wait(next);
  }
  EXPECT_GE(enabled_at, 3);
  EXPECT_LE(enabled_at, 8) << "three transitions, a cycle of PDO latency each";
  EXPECT_EQ(d1.dev.sw, kSwOe);
  EXPECT_EQ(d2.dev.sw, kSwOe);
  ASSERT_GT(imu_seen.size(), 390U);
  for (std::size_t i = 1; i < imu_seen.size(); ++i) ASSERT_EQ(imu_seen[i], imu_seen[i - 1] + 1);
  EXPECT_TRUE(b.hb.all_alive());
  EXPECT_EQ(b.hb.find(0, 1)->state, NmtState::kOperational);
  EXPECT_EQ(b.hb.find(0, 20)->state, NmtState::kOperational);

  // Drive 2 falls silent: lost after its 250 ms consumer time.
  d2.node.set_value<std::uint16_t>(kProducerHeartbeat, 0, 0);
  const std::int64_t t0 = b.net.now_ns();
  while (b.hb.poll(b.net.now_ns()).lost == 0) {
    b.runner.wait(1'000'000);
    ASSERT_LT(b.net.now_ns() - t0, 1'000'000'000) << "never lost";
  }
  EXPECT_TRUE(b.hb.find(0, 2)->lost);
  EXPECT_FALSE(b.hb.find(0, 1)->lost);
  const std::string text = b.hb.describe(1);
  EXPECT_EQ(text.rfind("node 2: heartbeat lost: silent for ", 0), 0U) << text;
  EXPECT_NE(text.find("(timeout 250 ms), last state operational"), std::string::npos) << text;
}

}  // namespace
}  // namespace ilcan::drivers::canopen
