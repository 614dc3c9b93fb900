// Helpers of the libFuzzer targets: a byte reader over the fuzz input, and a CanBus whose
// receive() hands out frames the input describes (the harness's own bus: what arrives on a
// real bus is whatever a device or an attacker sends, which is what the input stands for).
#pragma once

#include <algorithm>
#include <array>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "ilcan/config/robot_config.hpp"
#include "ilcan/drivers/can_bus.hpp"
#include "ilcan/drivers/can_frame.hpp"

namespace ilcan::fuzz {

//! Takes values from the front of the input; past its end everything is 0.
class Input {
 public:
  Input(const std::uint8_t* data, std::size_t size) : data_(data), size_(size) {}
  [[nodiscard]] bool empty() const noexcept { return pos_ >= size_; }
  std::uint8_t u8() noexcept { return pos_ < size_ ? data_[pos_++] : 0; }
  std::uint16_t u16() noexcept { return static_cast<std::uint16_t>(u8() | (u8() << 8)); }
  std::uint32_t u32() noexcept { return u16() | (static_cast<std::uint32_t>(u16()) << 16); }
  //! A frame: flags byte (extended/remote/error/FD), id, length, payload.
  drivers::CanFrame frame() noexcept {
    drivers::CanFrame f;
    const std::uint8_t kind = u8();
    f.flags = static_cast<std::uint8_t>(kind & (drivers::kExtended | drivers::kRemote |
                                                drivers::kError | drivers::kFd));
    f.id = f.extended() ? (u32() & 0x1FFFFFFFU) : (u16() & 0x7FFU);
    static constexpr std::array<std::uint8_t, 16> kFdLens = {0, 1, 2,  3,  4,  5,  6,  7,
                                                             8, 12, 16, 20, 24, 32, 48, 64};
    f.len = f.fd() ? kFdLens[u8() % 16] : static_cast<std::uint8_t>(u8() % 9);  // what SocketCAN gives
    for (std::size_t i = 0; i < f.len; ++i) f.data[i] = u8();
    return f;
  }
  //! The rest of the input as text.
  std::string_view rest() noexcept {
    const std::size_t at = std::min(pos_, size_);
    pos_ = size_;
    return {reinterpret_cast<const char*>(data_) + at, size_ - at};
  }

 private:
  const std::uint8_t* data_;
  std::size_t size_;
  std::size_t pos_ = 0;
};

//! `interfaces` interfaces; receive() returns what was queued with push(); send() accepts all.
class ScriptBus final : public drivers::CanBus {
 public:
  explicit ScriptBus(std::size_t interfaces) : names_(interfaces) {
    for (std::size_t i = 0; i < interfaces; ++i) names_[i] = "can" + std::to_string(i);
  }
  void push(const drivers::RxFrame& f) { queue_.push_back(f); }
  [[nodiscard]] std::size_t sent() const noexcept { return sent_; }

  [[nodiscard]] std::size_t interface_count() const noexcept override { return names_.size(); }
  [[nodiscard]] std::string_view interface_name(std::size_t i) const noexcept override {
    return i < names_.size() ? std::string_view(names_[i]) : std::string_view();
  }
  [[nodiscard]] bool fd_capable(std::size_t) const noexcept override { return true; }
  drivers::SendResult send(std::size_t iface, std::span<const drivers::CanFrame> frames) noexcept override {
    if (iface >= names_.size()) return {0, drivers::BusStatus::kInvalid};
    sent_ += frames.size();
    return {frames.size(), drivers::BusStatus::kOk};
  }
  std::size_t receive(std::span<drivers::RxFrame> out) noexcept override {
    const std::size_t n = std::min(out.size(), queue_.size() - head_);
    std::copy_n(queue_.begin() + static_cast<std::ptrdiff_t>(head_), n, out.begin());
    head_ += n;
    return n;
  }
  [[nodiscard]] const drivers::BusCounters& counters(std::size_t) const noexcept override {
    return counters_;
  }

 private:
  std::vector<std::string> names_;
  std::vector<drivers::RxFrame> queue_;
  std::size_t head_ = 0;
  std::size_t sent_ = 0;
  drivers::BusCounters counters_{};
};

//! The shipped config/default.yaml, loaded once (ILCAN_SOURCE_DIR: the harness's definition).
inline const config::RobotConfig& default_config() {
  static const auto cfg =
      config::load_robot_config(std::string(ILCAN_SOURCE_DIR) + "/config/default.yaml");
  return cfg;
}

//! A broken contract: print and abort (libFuzzer keeps the input).
[[noreturn]] inline void broken(const char* target, const std::string& what) {
  std::fprintf(stderr, "%s contract broken: %s\n", target, what.c_str());
  std::abort();
}

}  // namespace ilcan::fuzz
