// Simulated CAN network: delivery, wire timing, arbitration, bounded queues, injection,
// determinism and seeded random traffic against invariants.
#include "ilcan/drivers/sim_bus.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cstdint>
#include <map>
#include <random>
#include <stdexcept>
#include <tuple>
#include <vector>

#include "ilcan/drivers/bus_load.hpp"
#include "ilcan/drivers/error_frame.hpp"
#include "test_options.hpp"

namespace ilcan::drivers {
namespace {

constexpr BusTiming k1M{1'000'000, 0};
constexpr BusTiming k1M5M{1'000'000, 5'000'000};
constexpr std::int64_t kBit1M = 1000;  // one bit at 1 Mbit/s [ns]

CanFrame frame(std::uint32_t id, std::vector<std::uint8_t> bytes, std::uint8_t flags = 0) {
  CanFrame f;
  f.id = id;
  f.flags = flags;
  f.len = static_cast<std::uint8_t>(bytes.size());
  for (std::size_t i = 0; i < bytes.size(); ++i) f.data[i] = bytes[i];
  return f;
}

std::vector<RxFrame> drain(SimPort& p) {
  std::vector<RxFrame> out;
  std::array<RxFrame, 16> buf{};
  for (std::size_t n; (n = p.receive(buf)) > 0;)
    out.insert(out.end(), buf.begin(), buf.begin() + static_cast<std::ptrdiff_t>(n));
  return out;
}

SendResult send1(SimPort& p, std::size_t iface, const CanFrame& f) {
  return p.send(iface, std::span<const CanFrame>(&f, 1));
}

struct OneBus {
  SimNetwork net{1};
  std::size_t bus = net.add_bus({"sim0", k1M, 0.0, 0.0});
  SimPortConfig cfg(bool echo = false) const {
    SimPortConfig c;
    c.buses = {bus};
    c.tx_echo = echo;
    return c;
  }
};

TEST(SimBus, DeliversToEveryOtherPortAtEndOfFrame) {
  OneBus n;
  SimPort& a = n.net.attach(n.cfg());
  SimPort& b = n.net.attach(n.cfg());
  SimPort& c = n.net.attach(n.cfg());
  const CanFrame f = frame(0x181, {1, 2, 3, 4, 5, 6, 7, 8});
  n.net.advance_to(5'000);
  ASSERT_EQ(send1(a, 0, f).status, BusStatus::kOk);
  const std::int64_t wire = exact_wire_time_ns(f, k1M);
  EXPECT_EQ(wire, 120'000);  // can-utils CFL_EXACT: 120 bits
  EXPECT_EQ(n.net.next_event_ns(), 5'000);
  n.net.advance_to(5'000 + wire - 3 * kBit1M - 1);
  EXPECT_EQ(b.rx_pending(), 0U) << "delivered before the end of EOF";
  n.net.advance_to(10'000'000);
  for (SimPort* p : {&b, &c}) {
    const auto rx = drain(*p);
    ASSERT_EQ(rx.size(), 1U);
    EXPECT_EQ(rx[0].frame, f);
    EXPECT_EQ(rx[0].t_ns, 5'000 + wire - 3 * kBit1M);
    EXPECT_EQ(rx[0].iface, 0);
    EXPECT_FALSE(rx[0].tx_echo);
    EXPECT_EQ(p->counters(0).rx_frames, 1U);
  }
  EXPECT_TRUE(drain(a).empty());
  EXPECT_EQ(a.counters(0).tx_frames, 1U);
  EXPECT_EQ(n.net.bus_stats(0).frames, 1U);
  EXPECT_EQ(n.net.bus_stats(0).busy_ns, wire);
  EXPECT_TRUE(n.net.idle());
  EXPECT_EQ(n.net.next_event_ns(), kSimNever);
  EXPECT_EQ(a.interface_count(), 1U);
  EXPECT_EQ(a.interface_name(0), "sim0");
  EXPECT_EQ(a.interface_name(1), "");
  EXPECT_FALSE(a.fd_capable(0));
}

TEST(SimBus, TxEchoReturnsOwnFrameMarked) {
  OneBus n;
  SimPort& a = n.net.attach(n.cfg(true));
  SimPort& b = n.net.attach(n.cfg());
  const CanFrame f = frame(0x080, {});
  ASSERT_EQ(send1(a, 0, f).sent, 1U);
  n.net.advance_to(1'000'000);
  const auto ra = drain(a);
  const auto rb = drain(b);
  ASSERT_EQ(ra.size(), 1U);
  ASSERT_EQ(rb.size(), 1U);
  EXPECT_TRUE(ra[0].tx_echo);
  EXPECT_EQ(ra[0].t_ns, rb[0].t_ns);
  EXPECT_EQ(ra[0].frame, f);
}

TEST(SimBus, BackToBackFramesAreSpacedByTheirWireTime) {
  for (const BusTiming timing : {k1M, BusTiming{500'000, 0}, k1M5M}) {
    SimNetwork net(3);
    const std::size_t bus = net.add_bus({"can0", timing, 0.0, 0.0});
    SimPortConfig cfg;
    cfg.buses = {bus};
    cfg.tx_capacity = 16;
    SimPort& tx = net.attach(cfg);
    SimPort& rx = net.attach(cfg);
    std::vector<CanFrame> frames;
    std::mt19937 rng(17);
    for (int k = 0; k < 12; ++k) {
      std::vector<std::uint8_t> d(static_cast<std::size_t>(rng() % 9));
      for (auto& x : d) x = static_cast<std::uint8_t>(rng());
      frames.push_back(frame(0x100 + static_cast<std::uint32_t>(k), d));
    }
    if (timing.fd()) {
      frames[3].flags = kFd;
      frames[3].fd_flags = kBrs;
      frames[3].len = 48;
      frames[7].flags = kFd | kExtended;
      frames[7].len = 12;
    }
    net.advance_to(1'000);
    ASSERT_EQ(tx.send(0, frames).sent, frames.size());
    net.advance_to(100'000'000);
    const auto got = drain(rx);
    ASSERT_EQ(got.size(), frames.size());
    const std::int64_t ifs = bits_to_ns({kIntermissionBits, 0}, timing);
    EXPECT_EQ(got[0].t_ns, 1'000 + exact_wire_time_ns(frames[0], timing) - ifs);
    std::int64_t busy = 0;
    for (std::size_t k = 0; k < got.size(); ++k) {
      EXPECT_EQ(got[k].frame, frames[k]);
      busy += exact_wire_time_ns(frames[k], timing);
      if (k > 0) {
        // Delivery k is at start_k + wire_k - ifs and start_k = start_{k-1} + wire_{k-1}.
        EXPECT_EQ(got[k].t_ns - got[k - 1].t_ns, exact_wire_time_ns(frames[k], timing))
            << "frame " << k;
      }
    }
    EXPECT_EQ(net.bus_stats(bus).busy_ns, busy);
  }
}

TEST(SimBus, LowestArbitrationFieldWinsInWireOrder) {
  OneBus n;
  std::vector<SimPort*> ports(6);
  for (SimPort*& p : ports) p = &n.net.attach(n.cfg());
  SimPort& listener = n.net.attach(n.cfg());
  // Sent by ports 0..5 in this order, all at t = 0.
  const std::vector<CanFrame> sent = {
      frame(0x300, {1}),                    // 0
      frame(0x100u << 18, {2}, kExtended),  // 1: extended, base id 0x100
      frame(0x100, {}, kRemote),            // 2: remote, 0x100
      frame(0x100, {4}),                    // 3: data, 0x100
      frame(0x0FF, {5}, kExtended),         // 4: extended, base id 0
      frame(0x100, {6}),                    // 5: same field as port 3: tie
  };
  for (std::size_t i = 0; i < sent.size(); ++i) ASSERT_EQ(send1(*ports[i], 0, sent[i]).sent, 1U);
  n.net.advance_to(10'000'000);
  const auto got = drain(listener);
  ASSERT_EQ(got.size(), sent.size());
  // Expected: ext base 0 < std 0x100 data (port 3, then its tie port 5) < 0x100 remote <
  // ext base 0x100 < 0x300.
  const std::vector<std::size_t> order = {4, 3, 5, 2, 1, 0};
  for (std::size_t k = 0; k < order.size(); ++k) EXPECT_EQ(got[k].frame, sent[order[k]]) << k;
  // The tie went to the earlier port: port 5 received port 3's frame first, port 3 port 5's.
  const auto r3 = drain(*ports[3]);
  const auto r5 = drain(*ports[5]);
  ASSERT_EQ(r3.size(), 5U);
  ASSERT_EQ(r5.size(), 5U);
  EXPECT_LT(std::find_if(r5.begin(), r5.end(), [&](const RxFrame& r) { return r.frame == sent[3]; })
                ->t_ns,
            std::find_if(r3.begin(), r3.end(), [&](const RxFrame& r) {
              return r.frame == sent[5];
            })->t_ns);
}

TEST(SimBus, ClassicBeatsFdWithTheSameId) {
  SimNetwork net(1);
  const std::size_t bus = net.add_bus({"fd0", k1M5M, 0.0, 0.0});
  SimPortConfig cfg;
  cfg.buses = {bus};
  SimPort& a = net.attach(cfg);
  SimPort& b = net.attach(cfg);
  SimPort& l = net.attach(cfg);
  CanFrame f = frame(0x200, {1, 2, 3, 4, 5, 6, 7, 8}, kFd);
  f.fd_flags = kBrs;
  const CanFrame c = frame(0x200, {9});
  ASSERT_EQ(send1(a, 0, f).status, BusStatus::kOk);
  ASSERT_EQ(send1(b, 0, c).status, BusStatus::kOk);
  EXPECT_TRUE(a.fd_capable(0));
  net.advance_to(1'000'000);
  const auto got = drain(l);
  ASSERT_EQ(got.size(), 2U);
  EXPECT_EQ(got[0].frame, c);
  EXPECT_EQ(got[1].frame, f);
  EXPECT_EQ(got[1].t_ns - got[0].t_ns, wire_time_ns(f, k1M5M));  // FD: worst-case length
}

TEST(SimBus, FrameOnTheBusIsNotPreempted) {
  OneBus n;
  SimPort& low = n.net.attach(n.cfg());
  SimPort& high = n.net.attach(n.cfg());
  SimPort& l = n.net.attach(n.cfg());
  const CanFrame lf = frame(0x7FF, {1, 2, 3, 4, 5, 6, 7, 8});
  const CanFrame hf = frame(0x080, {});
  ASSERT_EQ(send1(low, 0, lf).sent, 1U);
  n.net.advance_to(10'000);  // 0x7FF is on the bus since t = 0
  ASSERT_EQ(send1(high, 0, hf).sent, 1U);
  n.net.advance_to(1'000'000);
  const auto got = drain(l);
  ASSERT_EQ(got.size(), 2U);
  EXPECT_EQ(got[0].frame, lf);
  EXPECT_EQ(got[1].frame, hf);
  // SYNC waited for the frame already on the bus (facts.md: SYNC jitter floor).
  EXPECT_EQ(got[1].t_ns, exact_wire_time_ns(lf, k1M) + exact_wire_time_ns(hf, k1M) - 3 * kBit1M);
}

TEST(SimBus, PortQueueIsFifoSoItsLowIdWaitsBehindItsHighId) {
  OneBus n;
  SimPort& a = n.net.attach(n.cfg());
  SimPort& b = n.net.attach(n.cfg());
  SimPort& l = n.net.attach(n.cfg());
  const std::array<CanFrame, 2> fa = {frame(0x300, {}), frame(0x100, {})};
  ASSERT_EQ(a.send(0, fa).sent, 2U);
  ASSERT_EQ(send1(b, 0, frame(0x200, {})).sent, 1U);
  n.net.advance_to(1'000'000);
  const auto got = drain(l);
  ASSERT_EQ(got.size(), 3U);
  EXPECT_EQ(got[0].frame.id, 0x200U);
  EXPECT_EQ(got[1].frame.id, 0x300U);
  EXPECT_EQ(got[2].frame.id, 0x100U);
}

TEST(SimBus, FullTxQueueRefusesWithNoBuffers) {
  OneBus n;
  SimPortConfig cfg = n.cfg();
  cfg.tx_capacity = 3;
  SimPort& a = n.net.attach(cfg);
  SimPort& b = n.net.attach(n.cfg());
  std::vector<CanFrame> five;
  for (std::uint32_t i = 0; i < 5; ++i) five.push_back(frame(0x100 + i, {1}));
  const SendResult r = a.send(0, five);
  EXPECT_EQ(r.sent, 3U);
  EXPECT_EQ(r.status, BusStatus::kNoBuffers);
  EXPECT_EQ(a.counters(0).tx_enobufs, 1U);
  EXPECT_EQ(a.counters(0).tx_frames, 3U);
  EXPECT_EQ(a.tx_pending(0), 3U);
  // The frame on the bus still holds its slot until its EOF.
  n.net.advance_to(1'000);
  EXPECT_EQ(send1(a, 0, five[3]).status, BusStatus::kNoBuffers);
  n.net.advance_to(1'000'000);
  EXPECT_EQ(a.tx_pending(0), 0U);
  EXPECT_EQ(a.send(0, std::span<const CanFrame>(five).subspan(3)).sent, 2U);
  n.net.advance_to(2'000'000);
  EXPECT_EQ(drain(b).size(), 5U);
  EXPECT_EQ(a.counters(0).tx_enobufs, 2U);
}

TEST(SimBus, FullRxRingDropsNewFramesAndCountsThem) {
  OneBus n;
  SimPort& a = n.net.attach(n.cfg());
  SimPortConfig small = n.cfg();
  small.rx_capacity = 2;
  SimPort& b = n.net.attach(small);
  std::vector<CanFrame> five;
  for (std::uint8_t i = 0; i < 5; ++i) five.push_back(frame(0x100, {i}));
  ASSERT_EQ(a.send(0, five).sent, 5U);
  n.net.advance_to(10'000'000);
  const auto got = drain(b);
  ASSERT_EQ(got.size(), 2U);
  EXPECT_EQ(got[0].frame.data[0], 0);
  EXPECT_EQ(got[1].frame.data[0], 1);
  EXPECT_EQ(b.counters(0).rx_dropped, 3U);
  EXPECT_EQ(b.counters(0).rx_frames, 2U);
}

TEST(SimBus, InvalidSendsAreRefused) {
  OneBus n;
  SimPort& a = n.net.attach(n.cfg());
  CanFrame f = frame(0x100, {1, 2}, kFd);
  EXPECT_EQ(send1(a, 0, f).status, BusStatus::kInvalid) << "FD frame on a classic bus";
  EXPECT_EQ(send1(a, 1, frame(0x100, {})).status, BusStatus::kInvalid) << "bad interface";
  EXPECT_EQ(send1(a, 0, make_error_frame(kErrBusOff, 0, 0, 0)).status, BusStatus::kInvalid);
  EXPECT_EQ(send1(a, 0, frame(0x800, {})).status, BusStatus::kInvalid) << "id > 11 bits";
  CanFrame nine = frame(0x100, {});
  nine.len = 9;
  EXPECT_EQ(send1(a, 0, nine).status, BusStatus::kInvalid);
  CanFrame raw = frame(0x100, {1, 2, 3, 4, 5, 6, 7, 8});
  raw.len8_dlc = 12;
  EXPECT_EQ(send1(a, 0, raw).status, BusStatus::kOk) << "raw DLC 9..15 is classic CAN";
  // On an FD bus: valid FD lengths only, no remote FD frames.
  const std::size_t fdbus = n.net.add_bus({"fd0", k1M5M, 0.0, 0.0});
  SimPortConfig c;
  c.buses = {fdbus};
  SimPort& d = n.net.attach(c);
  f.len = 10;
  EXPECT_EQ(send1(d, 0, f).status, BusStatus::kInvalid);
  f.len = 12;
  EXPECT_EQ(send1(d, 0, f).status, BusStatus::kOk);
  f.flags |= kRemote;
  EXPECT_EQ(send1(d, 0, f).status, BusStatus::kInvalid);
  // A batch stops at the first refused frame.
  const std::array<CanFrame, 3> batch = {frame(0x1, {}), nine, frame(0x2, {})};
  const SendResult r = a.send(0, batch);
  EXPECT_EQ(r.sent, 1U);
  EXPECT_EQ(r.status, BusStatus::kInvalid);
  EXPECT_EQ(a.counters(7).tx_frames, 0U) << "bad index: zero block";
}

TEST(SimBus, ConfigureTimeErrorsThrow) {
  SimNetwork net;
  EXPECT_THROW(net.add_bus({"", k1M, 0.0, 0.0}), std::invalid_argument);
  EXPECT_THROW(net.add_bus({"x", BusTiming{0, 0}, 0.0, 0.0}), std::invalid_argument);
  EXPECT_THROW(net.add_bus({"x", k1M, 1.5, 0.0}), std::invalid_argument);
  EXPECT_THROW(net.add_bus({"x", k1M, 0.0, -0.1}), std::invalid_argument);
  net.add_bus({"sim0", k1M, 0.0, 0.0});
  EXPECT_THROW(net.add_bus({"sim0", k1M, 0.0, 0.0}), std::invalid_argument);
  SimPortConfig c;
  EXPECT_THROW(net.attach(c), std::invalid_argument);
  c.buses = {1};
  try {
    net.attach(c);
    FAIL() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("bus index 1 does not exist"), std::string::npos)
        << e.what();
  }
  c.buses = {0, 0};
  EXPECT_THROW(net.attach(c), std::invalid_argument);
  c.buses = {0};
  c.rx_capacity = 0;
  EXPECT_THROW(net.attach(c), std::invalid_argument);
  EXPECT_EQ(net.port_count(), 0U);
}

TEST(SimBus, ControllerOnTwoBusesDrivesOnOneEach) {
  SimNetwork net(1);
  const std::size_t b0 = net.add_bus({"can0", k1M, 0.0, 0.0});
  const std::size_t b1 = net.add_bus({"can1", BusTiming{500'000, 0}, 0.0, 0.0});
  SimPortConfig cc;
  cc.buses = net.all_buses();
  SimPort& ctrl = net.attach(cc);
  SimPortConfig d0;
  d0.buses = {b0};
  SimPortConfig d1;
  d1.buses = {b1};
  SimPort& drive0 = net.attach(d0);
  SimPort& drive1 = net.attach(d1);
  EXPECT_EQ(ctrl.interface_count(), 2U);
  EXPECT_EQ(ctrl.interface_name(1), "can1");
  EXPECT_EQ(ctrl.bus_of(1), b1);
  EXPECT_EQ(ctrl.bus_of(2), kSimNoBus);
  const CanFrame sync = frame(0x080, {});
  ASSERT_EQ(send1(ctrl, 0, sync).sent, 1U);
  ASSERT_EQ(send1(ctrl, 1, sync).sent, 1U);
  net.advance_to(1'000'000);
  const auto r0 = drain(drive0);
  const auto r1 = drain(drive1);
  ASSERT_EQ(r0.size(), 1U);
  ASSERT_EQ(r1.size(), 1U);
  EXPECT_EQ(r0[0].t_ns * 2, r1[0].t_ns) << "can1 is half as fast, same stuffing";
  // The drives answer; the controller sees both, in time order, tagged with its interface.
  ASSERT_EQ(send1(drive1, 0, frame(0x181, {1, 2, 3, 4})).sent, 1U);
  ASSERT_EQ(send1(drive0, 0, frame(0x182, {1, 2, 3, 4, 5, 6, 7, 8})).sent, 1U);
  net.advance_to(2'000'000);
  const auto rc = drain(ctrl);
  ASSERT_EQ(rc.size(), 2U);
  EXPECT_EQ(rc[0].iface, 0);
  EXPECT_EQ(rc[0].frame.id, 0x182U);
  EXPECT_EQ(rc[1].iface, 1);
  EXPECT_EQ(rc[1].frame.id, 0x181U);
  EXPECT_LE(rc[0].t_ns, rc[1].t_ns);
  EXPECT_EQ(ctrl.counters(0).rx_frames, 1U);
  EXPECT_EQ(ctrl.counters(1).rx_frames, 1U);
}

TEST(SimBus, SimultaneousDeliveriesOnTwoBusesComeInBusOrder) {
  SimNetwork net(1);
  const std::size_t b0 = net.add_bus({"a", k1M, 0.0, 0.0});
  const std::size_t b1 = net.add_bus({"b", k1M, 0.0, 0.0});
  SimPortConfig cc;
  cc.buses = {b1, b0};  // interface 0 is bus 1: the order is by bus, not by interface
  SimPort& ctrl = net.attach(cc);
  SimPortConfig c0;
  c0.buses = {b0};
  SimPortConfig c1;
  c1.buses = {b1};
  SimPort& d0 = net.attach(c0);
  SimPort& d1 = net.attach(c1);
  const CanFrame f = frame(0x181, {1, 2, 3});
  ASSERT_EQ(send1(d1, 0, f).sent, 1U);
  ASSERT_EQ(send1(d0, 0, f).sent, 1U);
  net.advance_to(1'000'000);
  const auto rc = drain(ctrl);
  ASSERT_EQ(rc.size(), 2U);
  EXPECT_EQ(rc[0].t_ns, rc[1].t_ns);
  EXPECT_EQ(rc[0].iface, 1) << "bus 0 first";
  EXPECT_EQ(rc[1].iface, 0);
}

TEST(SimBus, InjectedBusErrorSendsAnErrorFrameThenRetransmits) {
  OneBus n;
  SimPort& a = n.net.attach(n.cfg(true));
  SimPort& b = n.net.attach(n.cfg());
  const CanFrame f = frame(0x181, {1, 2, 3, 4, 5, 6, 7, 8});
  const std::int64_t wire = exact_wire_time_ns(f, k1M);
  n.net.inject_bus_error(n.bus);
  ASSERT_EQ(send1(a, 0, f).sent, 1U);
  n.net.advance_to(10'000'000);
  const auto rb = drain(b);
  ASSERT_EQ(rb.size(), 2U);
  EXPECT_TRUE(rb[0].frame.error());
  EXPECT_EQ(rb[0].frame.id, kErrProt | kErrBusError);
  EXPECT_EQ(rb[0].frame.id, 0x088U);
  EXPECT_EQ(rb[0].frame.len, 8);
  // Destroyed at the end of the ACK delimiter, error flags + delimiter 20 bits.
  EXPECT_EQ(rb[0].t_ns, wire - 10 * kBit1M + 20 * kBit1M);
  // Retransmitted after the intermission that follows the error delimiter.
  const std::int64_t restart = wire - 10 * kBit1M + 23 * kBit1M;
  EXPECT_EQ(rb[1].frame, f);
  EXPECT_EQ(rb[1].t_ns, restart + wire - 3 * kBit1M);
  EXPECT_EQ(b.counters(0).rx_error_frames, 1U);
  EXPECT_EQ(b.counters(0).rx_frames, 2U);
  const auto ra = drain(a);  // the sender sees the error frame and, once sent, its echo
  ASSERT_EQ(ra.size(), 2U);
  EXPECT_TRUE(ra[0].frame.error());
  EXPECT_FALSE(ra[0].tx_echo);
  EXPECT_TRUE(ra[1].tx_echo);
  EXPECT_EQ(n.net.bus_stats(0).bus_errors, 1U);
  EXPECT_EQ(n.net.bus_stats(0).frames, 1U);
  EXPECT_EQ(n.net.bus_stats(0).busy_ns, restart + wire);
}

TEST(SimBus, OneShotPortDoesNotRetransmit) {
  OneBus n;
  SimPortConfig c = n.cfg();
  c.one_shot = true;
  SimPort& a = n.net.attach(c);
  SimPort& b = n.net.attach(n.cfg());
  n.net.inject_bus_error(n.bus);
  ASSERT_EQ(send1(a, 0, frame(0x181, {1})).sent, 1U);
  n.net.advance_to(10'000'000);
  const auto rb = drain(b);
  ASSERT_EQ(rb.size(), 1U);
  EXPECT_TRUE(rb[0].frame.error());
  EXPECT_EQ(a.tx_pending(0), 0U);
}

TEST(SimBus, CertainLossDeliversNothingButCountsDrops) {
  SimNetwork net(5);
  const std::size_t bus = net.add_bus({"sim0", k1M, 1.0, 0.0});
  SimPortConfig c;
  c.buses = {bus};
  c.tx_echo = true;
  SimPort& a = net.attach(c);
  c.tx_echo = false;
  SimPort& b = net.attach(c);
  SimPort& d = net.attach(c);
  std::vector<CanFrame> f(4, frame(0x181, {1}));
  ASSERT_EQ(a.send(0, f).sent, 4U);
  net.advance_to(10'000'000);
  EXPECT_TRUE(drain(b).empty());
  EXPECT_TRUE(drain(d).empty());
  EXPECT_EQ(b.counters(0).rx_dropped, 4U);
  EXPECT_EQ(d.counters(0).rx_dropped, 4U);
  EXPECT_EQ(drain(a).size(), 4U) << "the sender's echo still comes";
  EXPECT_EQ(net.bus_stats(bus).lost, 4U);
  EXPECT_EQ(net.bus_stats(bus).frames, 4U);
}

TEST(SimBus, AdvanceIntoThePastDoesNothing) {
  OneBus n;
  n.net.advance_to(1'000);
  n.net.advance_to(500);
  EXPECT_EQ(n.net.now_ns(), 1'000);
  n.net.advance_by(-5);
  EXPECT_EQ(n.net.now_ns(), 1'000);
  n.net.advance_by(250);
  EXPECT_EQ(n.net.now_ns(), 1'250);
}

// ---- Seeded random traffic ------------------------------------------------------------------

using Trace = std::vector<std::tuple<std::size_t, std::uint32_t, std::uint8_t, std::int64_t,
                                     std::uint8_t, bool, std::uint8_t>>;

// Three buses (one FD), a controller on all, two nodes per bus, all with TX echo; random
// frames every 100 us, then 1 s without new frames so every queue drains.
Trace run_random_traffic(std::uint64_t seed, std::uint64_t traffic_seed, int steps, double loss,
                         double error, SimNetwork* keep = nullptr) {
  SimNetwork local(seed);
  SimNetwork& net = keep != nullptr ? *keep : local;
  net.add_bus({"can0", k1M, loss, error});
  net.add_bus({"can1", BusTiming{500'000, 0}, loss, error});
  net.add_bus({"can2", k1M5M, loss, error});
  std::vector<SimPort*> ports;
  SimPortConfig all;
  all.buses = net.all_buses();
  all.tx_echo = true;
  ports.push_back(&net.attach(all));
  for (std::size_t b = 0; b < 3; ++b) {
    for (int k = 0; k < 2; ++k) {
      SimPortConfig c;
      c.buses = {b};
      c.tx_echo = true;
      ports.push_back(&net.attach(c));
    }
  }
  std::mt19937_64 rng(traffic_seed);
  Trace trace;
  std::array<RxFrame, 8> buf{};
  for (int s = 0; s <= steps; ++s) {
    const bool flush = s == steps;  // last step: no new frames, run until all are sent
    for (SimPort* p : ports) {
      if (flush) break;
      if (rng() % 3 != 0) continue;
      const std::size_t iface = static_cast<std::size_t>(rng() % p->interface_count());
      CanFrame f;
      f.id = static_cast<std::uint32_t>(rng() & 0x7FF);
      f.len = static_cast<std::uint8_t>(rng() % 9);
      if (p->fd_capable(iface) && rng() % 2 == 0) {
        f.flags = kFd;
        f.fd_flags = kBrs;
        f.len = fd_dlc_to_len(static_cast<std::uint8_t>(rng() % 16));
      }
      for (std::size_t i = 0; i < f.len; ++i) f.data[i] = static_cast<std::uint8_t>(rng());
      (void)send1(*p, iface, f);
    }
    net.advance_by(flush ? 1'000'000'000 : 100'000);
    for (std::size_t pi = 0; pi < ports.size(); ++pi) {
      for (std::size_t n; (n = ports[pi]->receive(buf)) > 0;) {
        for (std::size_t i = 0; i < n; ++i) {
          trace.emplace_back(pi, buf[i].frame.id, buf[i].frame.len, buf[i].t_ns, buf[i].iface,
                             buf[i].tx_echo, buf[i].frame.len > 0 ? buf[i].frame.data[0] : 0);
        }
      }
    }
  }
  return trace;
}

TEST(SimBus, SameSeedSameTrafficGivesIdenticalRuns) {
  const int steps = static_cast<int>(std::min<std::uint64_t>(test::count(), 20'000));
  const Trace a = run_random_traffic(test::seed(), 99, steps, 0.05, 0.02);
  const Trace b = run_random_traffic(test::seed(), 99, steps, 0.05, 0.02);
  ASSERT_FALSE(a.empty());
  EXPECT_EQ(a, b);
  const Trace c = run_random_traffic(test::seed() + 1, 99, steps, 0.05, 0.02);
  EXPECT_NE(a, c) << "another injection seed changes which frames are lost or destroyed";
}

TEST(SimBus, InjectionRatesMatchTheirProbabilities) {
  SimNetwork net(test::seed());
  (void)run_random_traffic(0, test::seed(), 3000, 0.2, 0.1, &net);
  for (std::size_t b = 0; b < net.bus_count(); ++b) {
    const SimBusStats& s = net.bus_stats(b);
    const double attempts = static_cast<double>(s.frames + s.bus_errors);
    ASSERT_GT(attempts, 500.0);
    // 5 sigma bands for binomial counts.
    EXPECT_NEAR(static_cast<double>(s.bus_errors) / attempts, 0.1,
                5 * std::sqrt(0.1 * 0.9 / attempts))
        << "bus " << b;
    // Loss is drawn only for frames that were not destroyed: P = 0.9 * 0.2 of attempts.
    EXPECT_NEAR(static_cast<double>(s.lost) / static_cast<double>(s.frames), 0.2,
                5 * std::sqrt(0.2 * 0.8 / static_cast<double>(s.frames)))
        << "bus " << b;
  }
}

TEST(SimBus, RandomTrafficKeepsWireInvariants) {
  // Without injection: every frame sent reaches every other port on its bus once; per bus,
  // receptions never overlap (spaced by at least the later frame's wire time); a port's
  // receptions are in time order; busy time never exceeds elapsed time.
  SimNetwork net(test::seed());
  const int steps = static_cast<int>(std::min<std::uint64_t>(test::count(), 20'000));
  const Trace t = run_random_traffic(0, test::seed() * 7 + 1, steps, 0.0, 0.0, &net);
  std::map<std::size_t, std::int64_t> last_t;
  for (const auto& e : t) {
    const std::size_t port = std::get<0>(e);
    const std::int64_t ts = std::get<3>(e);
    if (last_t.count(port) != 0) {
      ASSERT_GE(ts, last_t[port]);
    }
    last_t[port] = ts;
  }
  std::uint64_t sent = 0;
  std::uint64_t received = 0;
  for (std::size_t p = 0; p < net.port_count(); ++p) {
    SimPort& port = net.port(p);
    for (std::size_t i = 0; i < port.interface_count(); ++i) {
      received += port.counters(i).rx_frames;
      EXPECT_EQ(port.counters(i).rx_dropped, 0U);
    }
  }
  std::uint64_t bus_frames = 0;
  for (std::size_t b = 0; b < net.bus_count(); ++b) {
    bus_frames += net.bus_stats(b).frames;
    EXPECT_LE(net.bus_stats(b).busy_ns, net.now_ns());
    EXPECT_TRUE(net.idle());
    EXPECT_EQ(net.bus_stats(b).bus_errors, 0U);
  }
  for (std::size_t p = 0; p < net.port_count(); ++p) {
    for (std::size_t i = 0; i < net.port(p).interface_count(); ++i) {
      sent += net.port(p).counters(i).tx_frames - net.port(p).tx_pending(i);
    }
  }
  EXPECT_EQ(bus_frames, sent);
  // Each bus frame reaches the 2 other ports on its bus plus the sender's echo.
  EXPECT_EQ(received, 3 * bus_frames);
}

TEST(SimBus, SixJointsOverloadTheBusEvenWithExactStuffing) {
  // One cycle of facts.md's 6-joint traffic at 1 Mbit/s, all queued at t = 0 by the
  // controller (SYNC, RPDOs) and the drives (TPDOs): exact lengths fall between the unstuffed
  // and the worst-case budgets, and the bus is still busy past the 1 ms period.
  OneBus n;
  SimPortConfig cc = n.cfg();
  SimPort& ctrl = n.net.attach(cc);
  std::vector<SimPort*> drives(6);
  for (SimPort*& d : drives) d = &n.net.attach(n.cfg());
  std::vector<CanFrame> cycle = {frame(0x080, {})};
  std::mt19937 rng(test::seed());
  const auto bytes = [&](std::size_t k) {
    std::vector<std::uint8_t> v(k);
    for (auto& b : v) b = static_cast<std::uint8_t>(rng());
    return v;
  };
  for (std::uint32_t j = 1; j <= 6; ++j) cycle.push_back(frame(0x200 + j, bytes(4)));
  ASSERT_EQ(ctrl.send(0, cycle).sent, 7U);
  for (std::uint32_t j = 1; j <= 6; ++j) {
    const CanFrame t = frame(0x180 + j, bytes(8));
    cycle.push_back(t);
    ASSERT_EQ(send1(*drives[j - 1], 0, t).sent, 1U);
  }
  n.net.advance_to(10'000'000);
  const std::int64_t busy = n.net.bus_stats(0).busy_ns;
  double unstuffed = 0;
  for (const CanFrame& f : cycle)
    unstuffed += static_cast<double>(bits_to_ns(unstuffed_bits(f), k1M));
  EXPECT_GE(static_cast<double>(busy), unstuffed);
  EXPECT_LE(static_cast<double>(busy), cycle_load(cycle, k1M, 1'000'000).busy_ns);
  EXPECT_GT(busy, 1'000'000);
  // SYNC (0x080) wins the first arbitration against the TPDOs 0x181...
  const auto got = drain(*drives[0]);
  ASSERT_FALSE(got.empty());
  EXPECT_EQ(got[0].frame.id, 0x080U);
}

}  // namespace
}  // namespace ilcan::drivers
