// One emulated drive (node 3 unless told) on the test rig, booted at t = 0.
#pragma once

#include <algorithm>
#include <cstdio>
#include <string>

#include "ilcan/sim/drive_emulator.hpp"
#include "sim_rig.hpp"

namespace ilcan::sim::test {

inline DriveConfig node3() {
  DriveConfig c;
  c.node_id = 3;
  return c;
}

struct DriveBench {
  Rig rig;
  DriveEmulator drive;

  explicit DriveBench(const DriveConfig& c = node3(), MotorModel* motor = nullptr, bool boot = true)
      : drive(rig.port(), c, motor) {
    rig.add(drive);
    if (boot) {
      rig.run_to(1 * kMs);  // boots at t = 0; the boot-up message is discarded
      rig.take();
    }
  }
  //! Writes a controlword over SDO (expedited, 2 bytes) and runs 2 ms; expects the answer
  //! among what was heard (an EMCY may come too) and drops the rest.
  void cw(std::uint16_t v) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "603#2B406000%02X%02X0000", v & 0xFFU,
                  static_cast<unsigned>(v >> 8));
    rig.send(buf);
    rig.run_for(2 * kMs);
    const auto heard = rig.take();
    EXPECT_NE(std::find(heard.begin(), heard.end(), "583#6040600000000000"), heard.end())
        << "controlword " << v;
  }
  //! NMT start (node 3) and 2 ms.
  void start() { rig.command({"000#0103"}); }
};

}  // namespace ilcan::sim::test
