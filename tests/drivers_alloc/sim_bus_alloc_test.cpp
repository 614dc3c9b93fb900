// No allocation on the real-time path of the simulated bus and the bus-load model: every
// global operator new (and malloc/calloc/realloc) of this binary is counted while a LimitAlloc
// scope is open (tests/common/alloc_counter.hpp, in the spirit of Drake's LimitMalloc). Configure-time calls (add_bus, attach) run outside it.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cstdint>
#include <cstdlib>
#include <new>
#include <span>
#include <vector>

#include "ilcan/drivers/bus_load.hpp"
#include "ilcan/drivers/sim_bus.hpp"
#include "alloc_counter.hpp"
#include "test_options.hpp"

using ilcan::test::LimitAlloc;

namespace ilcan::drivers {
namespace {

TEST(SimBusAlloc, CounterSeesAnAllocation) {
  std::uint64_t n = 0;
  {
    LimitAlloc scope;
    void* p = ::operator new(24);  // a call, not a new-expression: cannot be elided
    ::operator delete(p);
    n = scope.count();
  }
  EXPECT_EQ(n, 1U);
}

TEST(SimBusAlloc, SendReceiveAdvanceAndInjectionAllocateNothing) {
  // Configure: three buses (one FD), a controller on all, two drives per bus, one node that
  // never reads (its ring overflows), loss and bus errors on.
  SimNetwork net(ilcan::test::seed());
  net.add_bus({"can0", BusTiming{1'000'000, 0}, 0.01, 0.01});
  net.add_bus({"can1", BusTiming{500'000, 0}, 0.01, 0.01});
  net.add_bus({"can2", BusTiming{1'000'000, 5'000'000}, 0.01, 0.01});
  SimPortConfig all;
  all.buses = net.all_buses();
  all.tx_echo = true;
  all.tx_capacity = 8;
  SimPort& ctrl = net.attach(all);
  std::vector<SimPort*> drives;
  for (std::size_t b = 0; b < 3; ++b)
    for (int k = 0; k < 2; ++k) {
      SimPortConfig c;
      c.buses = {b};
      drives.push_back(&net.attach(c));
    }
  SimPortConfig deaf;
  deaf.buses = {0};
  deaf.rx_capacity = 2;
  SimPort& sleeper = net.attach(deaf);

  std::array<CanFrame, 6> cycle{};
  cycle[0].id = 0x080;  // SYNC
  for (std::size_t j = 1; j < cycle.size(); ++j) {
    cycle[j].id = 0x200 + static_cast<std::uint32_t>(j);
    cycle[j].len = 4;
  }
  CanFrame fd;
  fd.id = 0x300;
  fd.flags = kFd;
  fd.fd_flags = kBrs;
  fd.len = 64;
  std::array<RxFrame, 16> buf{};
  const std::uint64_t cycles = std::min<std::uint64_t>(ilcan::test::count() * 10, 20'000);

  std::uint64_t news = 0;
  std::uint64_t received = 0;
  std::int64_t wire_sum = 0;
  {
    LimitAlloc scope;
    for (std::uint64_t k = 0; k < cycles; ++k) {
      const std::int64_t t0 = static_cast<std::int64_t>(k) * 1'000'000;  // 1 kHz
      for (std::size_t i = 0; i < ctrl.interface_count(); ++i) {
        (void)ctrl.send(i, cycle);  // more than the queue holds on the slow bus: ENOBUFS
        (void)ctrl.interface_name(i);
      }
      (void)ctrl.send(2, std::span<const CanFrame>(&fd, 1));
      (void)ctrl.send(0, std::span<const CanFrame>(&fd, 1));  // FD on classic: kInvalid
      if (k % 97 == 0) net.inject_bus_error(k % 3);
      net.advance_to(t0 + 300'000);
      for (SimPort* d : drives) {
        for (std::size_t n; (n = d->receive(buf)) > 0;) {
          received += n;
          for (std::size_t i = 0; i < n; ++i) {
            if (buf[i].frame.id != 0x080) continue;
            CanFrame tpdo;
            tpdo.id = 0x180 + static_cast<std::uint32_t>(d->index());
            tpdo.len = 8;
            (void)d->send(0, std::span<const CanFrame>(&tpdo, 1));
            wire_sum += exact_wire_time_ns(tpdo, BusTiming{}) + wire_time_ns(tpdo, BusTiming{});
          }
        }
      }
      while (net.next_event_ns() <= t0 + 999'999) net.advance_to(net.next_event_ns());
      net.advance_to(t0 + 999'999);
      for (std::size_t n; (n = ctrl.receive(buf)) > 0;) received += n;
      (void)net.idle();
      (void)cycle_load(cycle, BusTiming{}, 1'000'000);
    }
    news = scope.count();
  }
  EXPECT_EQ(news, 0U);
  // The run went through the paths it is meant to prove.
  EXPECT_GT(received, cycles * 10);
  EXPECT_GT(wire_sum, 0);
  EXPECT_GT(ctrl.counters(1).tx_enobufs, 0U);
  EXPECT_GT(sleeper.counters(0).rx_dropped, 0U);
  std::uint64_t errors = 0;
  std::uint64_t lost = 0;
  for (std::size_t b = 0; b < net.bus_count(); ++b) {
    errors += net.bus_stats(b).bus_errors;
    lost += net.bus_stats(b).lost;
  }
  EXPECT_GT(errors, 0U);
  EXPECT_GT(lost, 0U);
}

}  // namespace
}  // namespace ilcan::drivers
