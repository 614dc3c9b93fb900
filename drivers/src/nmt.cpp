// NMT commands and the SYNC producer (nmt.hpp).
#include "ilcan/drivers/nmt.hpp"

#include <span>
#include <stdexcept>
#include <string>

namespace ilcan::drivers::canopen {

BusStatus send_nmt(CanBus& bus, std::size_t iface, NmtCommand command, std::uint8_t node) noexcept {
  const CanFrame f = nmt_frame(command, node);
  return bus.send(iface, std::span<const CanFrame>(&f, 1)).status;
}

SyncProducer::SyncProducer(std::uint8_t counter_overflow) : overflow_(counter_overflow) {
  if (counter_overflow == 1 || counter_overflow > kSyncCounterMax)
    throw std::invalid_argument(
        "SyncProducer: counter overflow value (0x1019) must be 0 (no counter) or 2..240, found " +
        std::to_string(counter_overflow));
}

BusStatus SyncProducer::send(CanBus& bus, std::size_t iface) noexcept {
  const std::uint8_t counter_before = counter_;
  const std::uint64_t sent_before = sent_;
  const CanFrame f = next();
  const BusStatus st = bus.send(iface, std::span<const CanFrame>(&f, 1)).status;
  if (st != BusStatus::kOk) {
    counter_ = counter_before;
    sent_ = sent_before;
  }
  return st;
}

}  // namespace ilcan::drivers::canopen
