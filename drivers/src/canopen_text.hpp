// Private text helpers for CANopen messages (configure time; allocates).
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <string>

#include "ilcan/drivers/can_bus.hpp"

namespace ilcan::drivers::canopen::detail {

//! "0x" + `digits` upper-case hex digits.
inline std::string hex(std::uint32_t v, int digits) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "0x%0*X", digits, static_cast<unsigned>(v));
  return buf;
}

//! An object address as CANopen tools print it: "0x6061:00".
inline std::string object(std::uint16_t index, std::uint8_t sub) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "0x%04X:%02X", static_cast<unsigned>(index),
                static_cast<unsigned>(sub));
  return buf;
}

//! A duration [ns] in ms: "100 ms", "0.25 ms".
inline std::string ms(std::int64_t ns) {
  char buf[32];
  if (ns % 1'000'000 == 0)
    std::snprintf(buf, sizeof buf, "%lld ms", static_cast<long long>(ns / 1'000'000));
  else
    std::snprintf(buf, sizeof buf, "%.3f ms", static_cast<double>(ns) * 1e-6);
  return buf;
}

//! "node 3" on a single-interface bus, "node 3 on can1" when the bus has several.
inline std::string node_name(const CanBus& bus, std::size_t iface, std::uint8_t node) {
  std::string s = "node " + std::to_string(node);
  if (bus.interface_count() > 1) {
    s += " on ";
    s += bus.interface_name(iface);
  }
  return s;
}

}  // namespace ilcan::drivers::canopen::detail
