// The cyclic path of the emulators allocates nothing: a drive and an IMU node run 5000 cycles of
// SYNC, RPDO, heartbeats, segmented SDO, faults and resets, RPDO deadline faults, NMT stops with
// the 0x6007 quick stop (ramped by 0x6087), with global operator new counted
// around their step() calls (this file replaces operator new for the whole test binary; it only
// counts while g_counting is set).
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cstdlib>
#include <new>

#include "ilcan/drivers/sim_bus.hpp"
#include "ilcan/sim/drive_emulator.hpp"
#include "ilcan/sim/imu_node.hpp"
#include "sim_rig.hpp"

namespace {
std::atomic<bool> g_counting{false};
std::atomic<std::size_t> g_allocations{0};

void* counted_alloc(std::size_t n) {
  if (g_counting.load(std::memory_order_relaxed))
    g_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(n == 0 ? 1 : n)) return p;
  throw std::bad_alloc();
}
}  // namespace

void* operator new(std::size_t n) { return counted_alloc(n); }
void* operator new[](std::size_t n) { return counted_alloc(n); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }

namespace ilcan::sim::test {
namespace {

TEST(NoAlloc, CountingWorks) {
  g_allocations = 0;
  g_counting = true;
  void* p = ::operator new(16);  // a call, not a new-expression: never elided
  g_counting = false;
  ::operator delete(p);
  EXPECT_EQ(g_allocations.load(), 1U);
}

TEST(NoAlloc, EmulatorsCyclicPathAllocatesNothing) {
  drivers::SimNetwork net(7);
  const std::size_t bus = net.add_bus({"sim0", {1'000'000, 0}, 0.0, 0.0});
  drivers::SimPortConfig pc;
  pc.buses = {bus};
  pc.tx_capacity = 64;
  drivers::SimPort& master = net.attach(pc);
  DriveConfig dc;
  dc.node_id = 3;
  dc.initial_mode = 10;
  dc.heartbeat_ms = 10;
  DriveEmulator drive(net.attach(pc), dc);
  ImuConfig ic;
  ic.heartbeat_ms = 10;
  ImuNode imu(net.attach(pc), ic);

  const auto send = [&](std::string_view t) {
    const CanFrame f = frame(t);
    (void)master.send(0, std::span<const CanFrame>(&f, 1));
  };
  std::size_t tpdos = 0, sdo_answers = 0, rpdo_timeout_emcys = 0, quick_stop_cycles = 0;
  std::array<drivers::RxFrame, 64> rx{};
  const auto step_all = [&](std::int64_t t) {
    net.advance_to(t);
    g_counting = true;
    drive.step(t);
    imu.step(t);
    g_counting = false;
    for (std::size_t n; (n = master.receive(rx)) > 0;)
      for (std::size_t i = 0; i < n; ++i) {
        if (rx[i].frame.id == 0x183) ++tpdos;
        if (rx[i].frame.id == 0x583) ++sdo_answers;
        if (rx[i].frame.id == 0x083 && rx[i].frame.data[0] == 0x50 && rx[i].frame.data[1] == 0x82)
          ++rpdo_timeout_emcys;
      }
  };

  g_allocations = 0;
  std::int64_t t = 0;
  step_all(t);
  send("603#2316100164000100");  // consumer heartbeat of node 1, 100 ms
  send("603#2B00140503000000");  // RPDO1 deadline 3 ms
  send("603#2387600040420F00");  // torque slope 1000 x rated per s: ramped quick stops
  send("000#0100");
  for (int cycle = 0; cycle < 5000; ++cycle) {
    const int phase = cycle % 1000;
    if (phase == 500) drive.inject_fault(0x2310);
    if (phase == 600) drive.set_main_voltage(false);
    if (phase == 700) drive.set_main_voltage(true);
    if (phase == 800) imu.skip_samples(3);
    if (phase == 940) send("603#2B07600003000000");  // 0x6007 = 3: quick stop
    if (phase == 950) send("000#0200");              // NMT stop leaves operational: quick stop
    if (phase == 951) send("000#0100");
    if (phase == 990) send("603#2B07600001000000");  // 0x6007 = 1: fault
    // A master that walks the drive to operation enabled from where it is (fault reset edges
    // on alternate cycles). It sends no RPDO for 5 cycles at 900: the deadline faults the drive.
    std::string_view cw = "203#0F006400";
    switch (drive.state()) {
      case DriveState::kFault:
        cw = cycle % 2 != 0 ? "203#80000000" : "203#00000000";
        break;
      case DriveState::kSwitchOnDisabled:
        cw = "203#06006400";
        break;
      case DriveState::kReadyToSwitchOn:
        cw = "203#07006400";
        break;
      case DriveState::kQuickStopActive:
        ++quick_stop_cycles;
        break;
      default:
        break;
    }
    if (phase < 900 || phase >= 905) send(cw);
    send("080#");
    if (cycle % 50 == 0) send("701#05");
    if (cycle % 100 == 7) {  // a segmented upload, all requests back to back
      send("603#4008100000000000");
      send("603#6000000000000000");
      send("603#7000000000000000");
      send("603#6000000000000000");
    }
    if (cycle % 250 == 3) send("603#21002F000C000000");  // no such object: abort
    for (int sub = 1; sub <= 4; ++sub) step_all(t + sub * 250'000);
    t += 1'000'000;
  }
  EXPECT_EQ(g_allocations.load(), 0U);
  EXPECT_GT(tpdos, 4900U);
  EXPECT_GT(sdo_answers, 200U);
  EXPECT_EQ(drive.state(), DriveState::kOperationEnabled);
  EXPECT_GT(drive.device().stats().heartbeats_sent, 400U);
  EXPECT_EQ(drive.device().stats().heartbeats_lost, 0U);
  EXPECT_EQ(drive.device().stats().rpdo_timeouts, 5U);
  EXPECT_EQ(rpdo_timeout_emcys, 5U);
  EXPECT_GE(quick_stop_cycles, 5U) << "every NMT stop quick-stopped the drive";
}

}  // namespace
}  // namespace ilcan::sim::test
