// A CanBus in front of another, for tests and benchmarks that put a decorator in front of the
// controller's port (inject, drop, record, replay frames): everything is forwarded; a
// decorator overrides send() and/or receive() and reaches the port behind it as inner_.
// Header-only, noexcept and allocation-free like the buses it decorates.
#pragma once

#include <cstddef>
#include <span>
#include <string_view>

#include "ilcan/drivers/can_bus.hpp"

namespace ilcan::test {

class ForwardingBus : public drivers::CanBus {
 public:
  explicit ForwardingBus(drivers::CanBus& inner) noexcept : inner_(inner) {}
  std::size_t interface_count() const noexcept override { return inner_.interface_count(); }
  std::string_view interface_name(std::size_t i) const noexcept override {
    return inner_.interface_name(i);
  }
  bool fd_capable(std::size_t i) const noexcept override { return inner_.fd_capable(i); }
  drivers::SendResult send(std::size_t iface,
                           std::span<const drivers::CanFrame> frames) noexcept override {
    return inner_.send(iface, frames);
  }
  std::size_t receive(std::span<drivers::RxFrame> out) noexcept override {
    return inner_.receive(out);
  }
  const drivers::BusCounters& counters(std::size_t i) const noexcept override {
    return inner_.counters(i);
  }

 protected:
  drivers::CanBus& inner_;  //!< the bus behind
};

}  // namespace ilcan::test
