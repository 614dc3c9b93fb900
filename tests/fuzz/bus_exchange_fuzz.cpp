// libFuzzer target: the cyclic bus exchange of ilcan-rt (BusExchange::receive and its PDO,
// EMCY, heartbeat, NMT and error-frame decoders) against arbitrary traffic on the three buses
// of the default configuration: what a faulty drive, a second master or an attacker can send.
// Contract: no crash or UB; at most kMaxEvents events per cycle (more only counted); every
// event names a configured bus and a joint, the IMU or no device; describe() can name it.
#include <cstddef>
#include <cstdint>
#include <string>

#include "fuzz_support.hpp"
#include "ilcan/config/robot_config.hpp"
#include "ilcan/rt/bus_exchange.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto& cfg = ilcan::fuzz::default_config();
  ilcan::fuzz::Input in(data, size);
  ilcan::fuzz::ScriptBus bus(cfg.buses.size());
  ilcan::rt::BusExchange x(cfg, bus, {}, 50);
  x.set_master_heartbeat(cfg.master.node, 5);
  std::int64_t now = 0;
  x.arm_heartbeats(now);
  while (!in.empty()) {
    const std::size_t frames = in.u8() % 24;
    for (std::size_t k = 0; k < frames && !in.empty(); ++k) {
      ilcan::drivers::RxFrame rx;
      const std::uint8_t where = in.u8();
      rx.frame = in.frame();
      // Steer most ids to the ranges the exchange decodes: TPDO1/2 (0x180/0x280), EMCY
      // (0x080), heartbeat (0x700), NMT (0x000), SDO (0x580/0x600), of nodes 1..7 and 127.
      if (!rx.frame.extended() && (where & 0x80) == 0) {
        static constexpr std::uint32_t kBases[] = {0x180, 0x280, 0x080, 0x700, 0x000, 0x580, 0x600};
        rx.frame.id = kBases[where % 7] + (where & 0x40 ? 127U : (where >> 3) % 8);
      }
      rx.iface = static_cast<std::uint8_t>(in.u8() % (cfg.buses.size() + 1));
      rx.tx_echo = (where & 0x20) != 0;
      now += in.u8() * 1000;
      rx.t_ns = now;
      bus.push(rx);
    }
    now += 1'000'000;
    x.receive(now);
    if (x.events().size() > ilcan::rt::kMaxEvents)
      ilcan::fuzz::broken("bus exchange", "more events than kMaxEvents");
    for (const ilcan::rt::BusEvent& e : x.events()) {
      if (e.bus >= cfg.buses.size()) ilcan::fuzz::broken("bus exchange", "an event on no bus");
      if (e.device != ilcan::rt::kNoDevice && e.device != ilcan::rt::kImuDevice &&
          e.device >= cfg.joints.size())
        ilcan::fuzz::broken("bus exchange", "an event of no device");
      if (ilcan::rt::describe(e, cfg).empty()) ilcan::fuzz::broken("bus exchange", "no text");
    }
    for (std::size_t j = 0; j < x.joint_count(); ++j)
      x.set_command(j, in.u16(), static_cast<std::int16_t>(in.u16()));
    (void)x.transmit();
  }
  return 0;
}
