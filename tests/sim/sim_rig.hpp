// Test rig for the device emulators: one 1 Mbit/s SimNetwork bus, a raw "master" port that sends
// hand-built frames written in candump notation, and emulated devices stepped in virtual time
// at every bus event and every device timer, so timing assertions are exact.
#pragma once

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cstdint>
#include <functional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "ilcan/drivers/candump_log.hpp"
#include "ilcan/drivers/sim_bus.hpp"
#include "ilcan/sim/canopen_device.hpp"

namespace ilcan::sim::test {

using drivers::CanFrame;

inline constexpr std::int64_t kMs = 1'000'000;  //!< [ns]
inline constexpr std::int64_t kUs = 1'000;      //!< [ns]

//! candump text of a frame ("583#4F61600A00000000").
inline std::string text(const CanFrame& f) {
  char buf[160];
  const std::size_t n = drivers::format_frame(f, buf);
  return {buf, n};
}

//! A frame from candump text. @throws std::invalid_argument when text is not a frame.
inline CanFrame frame(std::string_view t) {
  CanFrame f;
  if (!drivers::parse_frame(t, f)) throw std::invalid_argument("not a frame: " + std::string(t));
  return f;
}

//! A frame the master received, with its receive time [ns].
struct Heard {
  std::int64_t t_ns;
  std::string text;
};

class Rig {
 public:
  drivers::SimNetwork net{1};
  std::size_t bus = net.add_bus({"sim0", {1'000'000, 0}, 0.0, 0.0});
  drivers::SimPort& master = net.attach(port_config());

  //! A port for a device on the bus.
  drivers::SimPort& port() { return net.attach(port_config()); }

  //! Registers a device (DriveEmulator, ImuNode, ...) to be stepped.
  template <class Device>
  void add(Device& d) {
    steps_.push_back([&d](std::int64_t t) { d.step(t); });
    wakeups_.push_back([&d] { return d.next_wakeup_ns(); });
  }

  //! Master sends one frame (candump text) now.
  void send(std::string_view t) {
    const CanFrame f = frame(t);
    ASSERT_EQ(master.send(0, std::span<const CanFrame>(&f, 1)).sent, 1U) << t;
  }

  //! Runs virtual time to t_ns, stepping every device at each bus event and device timer.
  void run_to(std::int64_t t_ns) {
    for (int guard = 0; guard < 10'000'000; ++guard) {
      std::int64_t next = net.next_event_ns();
      for (auto& w : wakeups_) next = std::min(next, w());
      next = std::max(next, net.now_ns());
      if (next > t_ns) break;
      net.advance_to(next);
      for (auto& s : steps_) s(next);
      collect();
      if (next == last_stall_) {
        if (++stalls_ > 1000) {
          ADD_FAILURE() << "rig makes no progress at t=" << next;
          return;
        }
      } else {
        last_stall_ = next;
        stalls_ = 0;
      }
    }
    net.advance_to(t_ns);
    for (auto& s : steps_) s(t_ns);
    collect();
  }
  void run_for(std::int64_t dt_ns) { run_to(net.now_ns() + dt_ns); }

  //! Everything the master heard since the last take().
  std::vector<Heard> take_heard() {
    std::vector<Heard> out;
    out.swap(heard_);
    return out;
  }
  //! The frames' texts only.
  std::vector<std::string> take() {
    std::vector<std::string> out;
    for (const Heard& h : take_heard()) out.push_back(h.text);
    return out;
  }
  //! Sends a request, runs 2 ms, returns the only frame heard (or a list of what was heard).
  std::string request(std::string_view t) {
    send(t);
    run_for(2 * kMs);
    const auto got = take();
    if (got.size() == 1) return got[0];
    std::string all = "<" + std::to_string(got.size()) + " frames:";
    for (const auto& g : got) all += " " + g;
    return all + ">";
  }
  //! Sends frames and runs 2 ms, discarding what was heard.
  void command(std::initializer_list<std::string_view> frames) {
    for (auto f : frames) send(f);
    run_for(2 * kMs);
    take();
  }

 private:
  drivers::SimPortConfig port_config() const {
    drivers::SimPortConfig c;
    c.buses = {bus};
    c.tx_capacity = 64;
    return c;
  }
  void collect() {
    std::array<drivers::RxFrame, 32> rx{};
    for (std::size_t n; (n = master.receive(rx)) > 0;)
      for (std::size_t i = 0; i < n; ++i) heard_.push_back({rx[i].t_ns, text(rx[i].frame)});
  }

  std::vector<std::function<void(std::int64_t)>> steps_;
  std::vector<std::function<std::int64_t()>> wakeups_;
  std::vector<Heard> heard_;
  std::int64_t last_stall_ = -1;
  int stalls_ = 0;
};

}  // namespace ilcan::sim::test
