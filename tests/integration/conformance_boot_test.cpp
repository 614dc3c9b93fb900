// The master's boot (drivers/canopen_boot) against the strict drive emulator and its vendor
// quirks (issue 16): the CiA 301 COB-ID sequence, a lost SDO frame (retry), absent optional
// objects (skipped with a note), a slow 0x6061 (configurable wait), a maximum number of mapped
// objects (a clear error naming the object and the abort), a drive that boots in fault.
#include <gtest/gtest.h>

#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "ilcan/drivers/canopen_boot.hpp"
#include "ilcan/drivers/sdo_runner.hpp"
#include "ilcan/drivers/sim_bus.hpp"
#include "ilcan/sim/drive_emulator.hpp"

using namespace ilcan;
namespace co = drivers::canopen;

namespace {

std::string io_text(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::string replace_once(std::string s, const std::string& from, const std::string& to) {
  const auto at = s.find(from);
  if (at != std::string::npos) s.replace(at, from.size(), to);
  return s;
}

drivers::SimPortConfig port_config(std::size_t bus) {
  drivers::SimPortConfig c;
  c.buses = {bus};
  c.tx_capacity = 64;
  return c;
}

struct Bench {
  explicit Bench(const sim::DriveConfig& c)
      : drive(net.attach(port_config(bus)), c),
        runner(master, co::sim_clock(net, [this](std::int64_t t) { drive.step(t); })) {}
  drivers::SimNetwork net{7};
  std::size_t bus = net.add_bus({"sim0", {1'000'000, 0}, 0.0, 0.0});
  drivers::SimPort& master = net.attach(port_config(bus));
  sim::DriveEmulator drive;
  co::SdoRunner runner;
};

sim::DriveConfig node3() {
  sim::DriveConfig c;
  c.node_id = 3;
  return c;
}

co::DriveBootConfig boot3() {
  co::DriveBootConfig c;
  c.node = 3;
  c.following_error_window = 20000;
  c.interpolation_period_us = 1000;
  c.velocity_tpdo = true;
  return c;
}

std::uint32_t cob(Bench& b, std::uint16_t index) {
  return b.runner.upload_value<std::uint32_t>(0, 3, index, 1);
}

TEST(ConformanceBoot, BootsTheStrictDrive) {
  Bench b(node3());
  const co::DriveBootInfo info = co::boot_drive(b.runner, boot3());
  EXPECT_TRUE(info.notes.empty());
  EXPECT_EQ(b.drive.mode_display(), 10);
  EXPECT_EQ(cob(b, 0x1800), 0x183U);
  EXPECT_EQ(cob(b, 0x1801), 0x283U) << "TPDO2 (velocity) made valid";
  EXPECT_EQ(b.runner.upload_value<std::uint8_t>(0, 3, 0x1A00, 0), 3U);
}

TEST(ConformanceBoot, NewCobIdOfAValidPdoGoesInAfterTheInvalidWrite) {
  // Fails on the master before issue 16: it wrote 0x80000190 to a PDO valid at 0x183.
  Bench b(node3());
  co::PdoConfig p{true, 1, co::kDriveTpdo1Mapping, co::kTransmissionSync, 0x190};
  ASSERT_EQ(cob(b, 0x1800), 0x183U) << "valid at its default id";
  co::configure_pdo(b.runner, 0, 3, p);
  EXPECT_EQ(cob(b, 0x1800), 0x190U);
  // And back, from a valid 0x190.
  p.cob_id = 0;
  co::configure_pdo(b.runner, 0, 3, p);
  EXPECT_EQ(cob(b, 0x1800), 0x183U);
}

TEST(ConformanceBoot, LostSdoFrameIsRetried) {
  Bench b(node3());
  b.drive.comm_faults().sdo_drop = 1;  // the first request goes unanswered
  EXPECT_NO_THROW(co::boot_drive(b.runner, boot3()));
  EXPECT_EQ(b.runner.retried(), 1U);
  // Without retries the same lost frame fails the boot, naming the object.
  Bench c(node3());
  c.drive.comm_faults().sdo_drop = 1;
  co::DriveBootConfig cfg = boot3();
  cfg.sdo_retries = 0;
  try {
    co::boot_drive(c.runner, cfg);
    FAIL() << "no exception";
  } catch (const co::SdoTransferError& e) {
    EXPECT_STREQ(e.what(), "node 3: SDO upload 0x1000:00 timed out after 100 ms (no response)");
  }
  // A drive that never answers: every attempt counted in the message.
  Bench d(node3());
  d.drive.comm_faults().sdo_silent = true;
  try {
    co::boot_drive(d.runner, boot3());
    FAIL() << "no exception";
  } catch (const co::SdoTransferError& e) {
    EXPECT_STREQ(e.what(),
                 "node 3: SDO upload 0x1000:00 timed out after 100 ms (no response); 3 attempts");
  }
}

TEST(ConformanceBoot, LateSdoAnswerAfterARetryIsDropped) {
  // The first answer comes 150 ms late (timeout 100 ms): the retry is answered at once; the
  // late answer must not be taken for a later upload's (it was, in the VM against
  // node-canopen: "response for 0x1403:01 expected, found 0x1402:01", the boot aborted).
  Bench b(node3());
  b.runner.set_retries(2);
  b.drive.comm_faults().sdo_late = 1;
  b.drive.comm_faults().sdo_late_ns = 150'000'000;
  EXPECT_EQ(b.runner.upload_value<std::uint32_t>(0, 3, 0x1000, 0), 0x00020192U);
  EXPECT_EQ(b.runner.retried(), 1U);
  // Uploads back to back for 100 ms: one is in flight when the late answer comes.
  const std::int64_t end = b.net.now_ns() + 100'000'000;
  while (b.net.now_ns() < end)
    ASSERT_NO_THROW((void)b.runner.upload_value<std::uint16_t>(0, 3, 0x6041, 0));
}

TEST(ConformanceBoot, AbsentOptionalObjectsAreSkippedWithANote) {
  sim::DriveConfig c = node3();
  c.absent_objects = {0x6065, 0x60C2};
  Bench b(c);
  const co::DriveBootInfo info = co::boot_drive(b.runner, boot3());
  ASSERT_EQ(info.notes.size(), 2U);
  EXPECT_EQ(info.notes[0],
            "node 3: 0x6065:00 following error window not written: the drive has no such object "
            "(abort 0x06020000)");
  EXPECT_EQ(info.notes[1],
            "node 3: 0x60C2:01 interpolation period value not written: the drive has no such "
            "object (abort 0x06020000)");
  EXPECT_EQ(b.drive.mode_display(), 10) << "the boot went on";
}

TEST(ConformanceBoot, AbsentSafetyObjectIsAnError) {
  sim::DriveConfig c = node3();
  c.absent_objects = {0x6087};
  Bench b(c);
  co::DriveBootConfig cfg = boot3();
  cfg.torque_slope = 5000;  // asked for: not optional
  try {
    co::boot_drive(b.runner, cfg);
    FAIL() << "no exception";
  } catch (const co::SdoTransferError& e) {
    EXPECT_EQ(e.index(), 0x6087);
    EXPECT_NE(std::string(e.what()).find("0x6087:00"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("0x06020000"), std::string::npos) << e.what();
  }
}

TEST(ConformanceBoot, SlowModeChangeNeedsItsTimeout) {
  sim::DriveConfig c = node3();
  c.mode_change_ns = 1'500'000'000;  // 1.5 s
  {
    Bench b(c);
    try {
      co::boot_drive(b.runner, boot3());  // default: 50 ms
      FAIL() << "no exception";
    } catch (const co::BootError& e) {
      EXPECT_NE(std::string(e.what()).find("0x6061:00 is 0 after writing 10 to 0x6060:00 and "
                                           "waiting 50 ms (mode_verify_timeout_ns)"),
                std::string::npos)
          << e.what();
    }
  }
  Bench b(c);
  co::DriveBootConfig cfg = boot3();
  cfg.mode_verify_timeout_ns = 3'000'000'000;
  const std::int64_t t0 = b.net.now_ns();
  const co::DriveBootInfo info = co::boot_drive(b.runner, cfg);
  EXPECT_EQ(info.mode_display, 10);
  EXPECT_GE(b.net.now_ns() - t0, 1'500'000'000);
  EXPECT_LT(b.net.now_ns() - t0, 1'600'000'000) << "polled, not waited out";
}

TEST(ConformanceBoot, TooManyMappedObjectsNamesTheObject) {
  sim::DriveConfig c = node3();
  c.max_mapped_objects = 2;
  c.default_pdo_mapping = false;
  Bench b(c);
  try {
    co::boot_drive(b.runner, boot3());
    FAIL() << "no exception";
  } catch (const co::SdoTransferError& e) {
    EXPECT_EQ(e.index(), 0x1A00);  // TPDO1 takes 3 entries: the count write is refused
    EXPECT_EQ(e.subindex(), 0);
    EXPECT_EQ(e.abort_code(), 0x06040042U);
    EXPECT_NE(std::string(e.what()).find("node 3: SDO download 0x1A00:00 aborted by the device: "
                                         "0x06040042"),
              std::string::npos)
        << e.what();
  }
}

TEST(ConformanceBoot, DriveBootingInFaultIsReset) {
  Bench b(node3());
  b.drive.set_boot_fault(0x5000);
  co::DriveBootConfig cfg = boot3();
  cfg.reset = co::BootReset::kResetNode;
  const co::DriveBootInfo info = co::boot_drive(b.runner, cfg);
  EXPECT_TRUE(info.fault_was_reset);
  EXPECT_EQ(info.fault_error_code, 0x5000);
  ASSERT_EQ(info.notes.size(), 1U);  // said in ilcan-rt's output ("activate: note: ...")
  EXPECT_NE(info.notes[0].find("node 3: drive was in fault at boot"), std::string::npos)
      << info.notes[0];
  EXPECT_NE(info.notes[0].find("0x5000"), std::string::npos) << info.notes[0];
  ASSERT_TRUE(info.last_emcy.has_value());
  EXPECT_EQ(info.last_emcy->code, 0x0000) << "the error reset came after the fault's EMCY";
  EXPECT_EQ(b.drive.state(), sim::DriveState::kSwitchOnDisabled);
}

// Step (i): identity and scaling against the configuration, before anything is written.
std::string boot_error(Bench& b, const co::DriveBootConfig& c) {
  try {
    (void)co::boot_drive(b.runner, c);
  } catch (const co::BootError& e) {
    return e.what();
  }
  ADD_FAILURE() << "the boot went through";
  return {};
}

TEST(ConformanceBoot, IdentityAndScalingMismatchesAreRefusedNamingNodeObjectExpectedAndRead) {
  sim::DriveConfig dc = node3();  // 0x1018 0x000004C1 / 0x00000402, 1000 mNm, 2^17 counts
  dc.gear_motor_revs = 243;
  dc.gear_shaft_revs = 2;  // 121.5
  const auto check = [&](co::DriveBootConfig c, const std::string& expected) {
    Bench b(dc);
    const std::string what = boot_error(b, c);
    EXPECT_NE(what.find(expected), std::string::npos) << what;
    EXPECT_NE(b.drive.mode_display(), 10) << "nothing written before the check";
  };
  co::DriveBootConfig c = boot3();
  c.vendor_id = 0x00000123;
  check(c, "node 3: 0x1018:01 vendor id: expected 0x00000123 (configuration), read "
           "0x000004C1");
  c = boot3();
  c.product_code = 0x00000999;
  check(c, "0x1018:02 product code: expected 0x00000999 (configuration), read 0x00000402");
  c = boot3();
  c.rated_torque_mNm = 1500;
  check(c, "0x6076:00 rated torque: expected 1500 mNm (configuration), read 1000 mNm");
  c = boot3();
  c.encoder_counts_per_rev = 4096;
  check(c, "0x608F:01 position encoder resolution: expected 4096 increments per motor "
           "revolution (configuration), read 131072 increments per 1 revolution(s)");
  c = boot3();
  c.gear_ratio = 120;
  check(c, "0x6091:01 gear ratio: expected gear ratio 120 (configuration), read 243 motor per 2 "
           "shaft revolution(s)");
  // All as the configuration says: the boot goes through.
  Bench b(dc);
  c = boot3();
  c.vendor_id = 0x000004C1;
  c.product_code = 0x00000402;
  c.rated_torque_mNm = 1000;
  c.encoder_counts_per_rev = 1U << 17;
  c.gear_ratio = 121.5;
  const co::DriveBootInfo info = co::boot_drive(b.runner, c);
  EXPECT_EQ(info.mode_display, 10);
  EXPECT_TRUE(info.notes.empty());
}

TEST(ConformanceBoot, AbsentScalingObjectsAreNotedNotRefused) {
  sim::DriveConfig dc = node3();
  dc.absent_objects = {0x608F, 0x6091};
  Bench b(dc);
  co::DriveBootConfig c = boot3();
  c.encoder_counts_per_rev = 4096;  // would mismatch, but the drive has no 0x608F
  c.gear_ratio = 100;
  const co::DriveBootInfo info = co::boot_drive(b.runner, c);
  ASSERT_EQ(info.notes.size(), 2U);
  EXPECT_EQ(info.notes[0], "node 3: 0x608F position encoder resolution not checked: the "
                           "drive has no such object");
  EXPECT_EQ(info.notes[1], "node 3: 0x6091 gear ratio not checked: the drive has no such "
                           "object");
}

TEST(ConformanceBoot, ProfileWritesGoOutAndSkippedObjectsAreLeftAlone) {
  Bench b(node3());
  co::DriveBootConfig c = boot3();
  c.extra_writes = {{0x6071, 0, 0xFFFE, 2}};  // target torque -2 (a vendor object in practice)
  c.skip = {0x6065, 0x60C2};
  const std::uint32_t window_before =
      b.runner.upload_value<std::uint32_t>(0, 3, co::kFollowingErrorWindow, 0);
  const co::DriveBootInfo info = co::boot_drive(b.runner, c);
  EXPECT_EQ(b.drive.od().get(b.drive.od().find(0x6071, 0)), -2);
  EXPECT_EQ(b.runner.upload_value<std::uint32_t>(0, 3, co::kFollowingErrorWindow, 0),
            window_before)
      << "0x6065 skipped: not written";
  ASSERT_EQ(info.notes.size(), 2U);
  EXPECT_EQ(info.notes[0], "node 3: 0x6065 following error window skipped (drive profile)");
  EXPECT_EQ(info.notes[1], "node 3: 0x60C2 interpolation period skipped (drive profile)");
}

TEST(ConformanceBoot, ProfileWritesThatFailOrTouchTheBootsObjectsStopTheBoot) {
  {
    Bench b(node3());
    co::DriveBootConfig c = boot3();
    c.extra_writes = {{0x2100, 0, 1, 1}};  // the drive has no 0x2100
    try {
      (void)co::boot_drive(b.runner, c);
      FAIL() << "no exception";
    } catch (const co::SdoTransferError& e) {
      EXPECT_NE(std::string(e.what()).find("0x2100"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("0x06020000"), std::string::npos) << e.what();
    }
  }
  Bench b(node3());
  co::DriveBootConfig c = boot3();
  c.extra_writes = {{0x6072, 0, 5000, 2}};  // max torque: the boot's own, from the limits
  try {
    (void)co::boot_drive(b.runner, c);
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("profile write 0x6072:00: the boot writes this object "
                                         "itself"),
              std::string::npos)
        << e.what();
  }
  c = boot3();
  c.skip = {0x6072};
  EXPECT_THROW((void)co::boot_drive(b.runner, c), std::invalid_argument);
}

}  // namespace

// rt::boot_devices leaves every node pre-operational; the controller's first cycle starts the
// configured nodes one by one, before its first SYNC (after the real-time setup of the thread
// that runs the loop): a foreign node on the bus (here a drive with node id 9 that is not in the
// configuration) stays pre-operational.
#include "ilcan/config/robot_config.hpp"
#include "ilcan/control/tables.hpp"
#include "ilcan/rt/controller.hpp"
#include "ilcan/rt/device_boot.hpp"
#include "ilcan/sim/device_rig.hpp"

namespace {

TEST(ConformanceBoot, NodesStayPreOperationalUntilTheFirstCycleStartsEachConfiguredNode) {
  const config::RobotConfig cfg =
      config::load_robot_config(std::string(ILCAN_SOURCE_DIR) + "/config/default.yaml");
  sim::DeviceRig rig(cfg);
  sim::DriveConfig fc;
  fc.node_id = 9;
  sim::DriveEmulator foreign(rig.network().attach(port_config(0)), fc);
  co::SdoRunner runner(rig.controller(), co::sim_clock(rig.network(), [&](std::int64_t t) {
                         rig.step_devices();
                         foreign.step(t);
                       }));
  rt::boot_devices(runner, cfg);
  runner.wait(5'000'000);
  // After the boot (ilcan-rt: during the real-time setup) nothing is started yet.
  for (std::size_t j = 0; j < rig.drive_count(); ++j)
    EXPECT_EQ(rig.drive(j).nmt_state(), sim::NmtState::kPreOperational) << "joint " << j;
  ASSERT_NE(rig.imu(), nullptr);
  EXPECT_EQ(rig.imu()->nmt_state(), sim::NmtState::kPreOperational);

  control::TablesHeader h;
  h.robot = cfg.robot;
  h.trajectory = "zeros";
  h.sample_period_s = static_cast<double>(cfg.control_period_us) * 1e-6;
  h.joints = cfg.joints.size();
  h.samples = 10;
  const control::Tables tables = control::Tables::zeros(h);
  rt::Controller ctl(cfg, tables, rig.controller());
  std::int64_t t = rig.network().now_ns();
  ctl.activate(t);
  t += 1'000'000;
  rig.run_until(t);
  foreign.step(t);
  (void)ctl.cycle(t);  // cycle 0: NMT start per node, then RPDOs and SYNC
  rig.run_until(t + 500'000);
  foreign.step(t + 500'000);
  for (std::size_t j = 0; j < rig.drive_count(); ++j)
    EXPECT_EQ(rig.drive(j).nmt_state(), sim::NmtState::kOperational) << "joint " << j;
  EXPECT_EQ(rig.imu()->nmt_state(), sim::NmtState::kOperational);
  EXPECT_EQ(foreign.nmt_state(), sim::NmtState::kPreOperational) << "not ours: not started";
}

TEST(ConformanceBoot, WithoutStartNodesTheControllerStartsNothing) {
  const config::RobotConfig cfg =
      config::load_robot_config(std::string(ILCAN_SOURCE_DIR) + "/config/default.yaml");
  sim::DeviceRig rig(cfg);
  co::SdoRunner runner(rig.controller(),
                       co::sim_clock(rig.network(), [&](std::int64_t) { rig.step_devices(); }));
  rt::boot_devices(runner, cfg);
  control::TablesHeader h;
  h.robot = cfg.robot;
  h.trajectory = "zeros";
  h.sample_period_s = static_cast<double>(cfg.control_period_us) * 1e-6;
  h.joints = cfg.joints.size();
  h.samples = 10;
  const control::Tables tables = control::Tables::zeros(h);
  rt::ControllerOptions o;
  o.start_nodes = false;
  rt::Controller ctl(cfg, tables, rig.controller(), {}, o);
  std::int64_t t = rig.network().now_ns();
  ctl.activate(t);
  for (int k = 0; k < 3; ++k) {
    t += 1'000'000;
    rig.run_until(t);
    (void)ctl.cycle(t);
  }
  for (std::size_t j = 0; j < rig.drive_count(); ++j)
    EXPECT_EQ(rig.drive(j).nmt_state(), sim::NmtState::kPreOperational) << "joint " << j;
}

}  // namespace

namespace {

// The profile reaches the boot through rt::drive_boot_config: timeouts (× time scale), identity,
// writes, skips; the joint's own scaling for 0x6076/0x608F/0x6091. A profile that writes an
// object the boot owns is refused at configure time with file:line.
TEST(ConformanceBoot, DeviceProfileReachesTheBootConfiguration) {
  std::string text = io_text(std::string(ILCAN_SOURCE_DIR) + "/config/default.yaml");
  text += "device_profiles:\n"
          "  slow:\n"
          "    sdo_timeout_ms: 300\n"
          "    sdo_retries: 4\n"
          "    boot_up_timeout_ms: 5000\n"
          "    mode_switch_timeout_ms: 3000\n"
          "    identity: {vendor_id: 0x4C1}\n"
          "    writes: [{index: 0x2001, sub: 1, value: 7, size: 1}]\n"
          "    skip: [0x60C2]\n";
  const std::string with = replace_once(text, "    node: 2\n", "    node: 2\n    profile: slow\n");
  const std::string src = std::string(ILCAN_SOURCE_DIR) + "/config/profile.yaml";  // urdf beside
  const config::RobotConfig cfg = config::parse_robot_config(with, src);
  rt::BootOptions o;
  o.time_scale = 2;
  const co::DriveBootConfig b = rt::drive_boot_config(cfg, 1, 0, o);
  EXPECT_EQ(b.sdo_timeout_ns, 600'000'000);
  EXPECT_EQ(b.sdo_retries, 4);
  EXPECT_EQ(b.boot_up_timeout_ns, 10'000'000'000);
  EXPECT_EQ(b.mode_verify_timeout_ns, 6'000'000'000);
  EXPECT_EQ(b.vendor_id, 0x4C1U);
  EXPECT_FALSE(b.product_code.has_value());
  ASSERT_EQ(b.extra_writes.size(), 1U);
  EXPECT_EQ(b.extra_writes[0].index, 0x2001);
  EXPECT_EQ(b.extra_writes[0].value, 7U);
  EXPECT_EQ(b.skip, (std::vector<std::uint16_t>{0x60C2}));
  EXPECT_EQ(b.rated_torque_mNm, 12000U);  // joint j2: 12 Nm
  EXPECT_EQ(b.encoder_counts_per_rev, cfg.joints[1].encoder_counts);
  EXPECT_EQ(b.gear_ratio, 120.0);
  // Without a profile: the defaults of before (100 ms, 2 retries, 50 ms for 0x6061).
  const co::DriveBootConfig d = rt::drive_boot_config(cfg, 0, 0, {});
  EXPECT_EQ(d.sdo_timeout_ns, co::kSdoDefaultTimeoutNs);
  EXPECT_EQ(d.sdo_retries, 2);
  EXPECT_EQ(d.mode_verify_timeout_ns, 50'000'000);

  const std::string owned = replace_once(with, "index: 0x2001", "index: 0x6072");
  const config::RobotConfig bad = config::parse_robot_config(owned, src);
  try {
    (void)rt::drive_boot_config(bad, 1, 0, {});
    FAIL() << "no exception";
  } catch (const config::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find(": device_profiles.slow.writes[0]: 0x6072:01 is written "
                                         "by the boot itself"),
              std::string::npos)
        << e.what();
    EXPECT_EQ(std::string(e.what()).rfind(src + ":", 0), 0U) << e.what();
  }
}

// The plant and the boot agree: rt::boot_devices on the default robot checks 0x6076, 0x608F and
// 0x6091 of every emulated drive against the configuration and boots; so does the example of
// per-drive profiles (config/profiles.yaml: identity, a write, 0x60C2 skipped on the wrist).
TEST(ConformanceBoot, ShippedConfigurationsPassTheScalingAndIdentityChecks) {
  for (const char* name : {"default.yaml", "profiles.yaml"}) {
    SCOPED_TRACE(name);
    const config::RobotConfig cfg =
        config::load_robot_config(std::string(ILCAN_SOURCE_DIR) + "/config/" + name);
    sim::DeviceRig rig(cfg);
    co::SdoRunner runner(rig.controller(),
                         co::sim_clock(rig.network(), [&](std::int64_t) { rig.step_devices(); }));
    const auto infos = rt::boot_devices(runner, cfg);
    ASSERT_EQ(infos.size(), 6U);
    const bool example = std::string(name) == "profiles.yaml";
    for (std::size_t j = 0; j < infos.size(); ++j) {
      ASSERT_EQ(infos[j].notes.size(), example && j >= 3 ? 1U : 0U) << "joint " << j;
      if (example && j >= 3) {
        EXPECT_NE(infos[j].notes[0].find("0x60C2 interpolation period skipped (drive profile)"),
                  std::string::npos)
            << infos[j].notes[0];
      }
    }
  }
}

}  // namespace
