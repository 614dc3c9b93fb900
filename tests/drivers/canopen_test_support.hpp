// Test helpers for the CANopen master tests: a bus that records what is sent and lets a test
// inject received frames, and a tiny scripted SDO server (object dictionary + knobs for
// misbehaviour) on a SimPort. Written for these tests only, independent of sim/'s emulators.
#pragma once

#include <gtest/gtest.h>

#include <array>
#include <cstdint>
#include <cstdio>
#include <deque>
#include <functional>
#include <map>
#include <optional>
#include <set>
#include <span>
#include <string>
#include <vector>

#include "ilcan/drivers/can_bus.hpp"
#include "ilcan/drivers/can_frame.hpp"
#include "ilcan/drivers/canopen.hpp"
#include "ilcan/drivers/heartbeat.hpp"
#include "ilcan/drivers/nmt.hpp"
#include "ilcan/drivers/sdo_client.hpp"
#include "ilcan/drivers/sim_bus.hpp"

namespace ilcan::drivers::test_support {

using canopen::NmtState;

//! Parses "605#2B17100064000000" (candump's compact form, classic standard frames only).
inline CanFrame frame(const std::string& text) {
  CanFrame f;
  const auto hash = text.find('#');
  f.id = static_cast<std::uint32_t>(std::stoul(text.substr(0, hash), nullptr, 16));
  const std::string data = text.substr(hash + 1);
  f.len = static_cast<std::uint8_t>(data.size() / 2);
  for (std::size_t i = 0; i < f.len; ++i)
    f.data[i] = static_cast<std::uint8_t>(std::stoul(data.substr(2 * i, 2), nullptr, 16));
  return f;
}

//! The compact form of a frame: "605#2B17100064000000".
inline std::string text(const CanFrame& f) {
  char buf[8];
  std::snprintf(buf, sizeof buf, "%03X#", static_cast<unsigned>(f.id));
  std::string s = buf;
  for (std::size_t i = 0; i < f.len; ++i) {
    std::snprintf(buf, sizeof buf, "%02X", static_cast<unsigned>(f.data[i]));
    s += buf;
  }
  return s;
}

inline RxFrame rx(const CanFrame& f, std::uint8_t iface = 0, std::int64_t t_ns = 0) {
  RxFrame r;
  r.frame = f;
  r.iface = iface;
  r.t_ns = t_ns;
  return r;
}

//! A CanBus that records sent frames and returns injected ones; send can be made to refuse.
class RecordingBus final : public CanBus {
 public:
  explicit RecordingBus(std::size_t interfaces = 1) : names_(interfaces) {
    for (std::size_t i = 0; i < interfaces; ++i) names_[i] = "rec" + std::to_string(i);
  }
  std::size_t interface_count() const noexcept override { return names_.size(); }
  std::string_view interface_name(std::size_t i) const noexcept override {
    return i < names_.size() ? std::string_view(names_[i]) : std::string_view();
  }
  bool fd_capable(std::size_t) const noexcept override { return false; }
  SendResult send(std::size_t iface, std::span<const CanFrame> frames) noexcept override {
    if (iface >= names_.size()) return {0, BusStatus::kInvalid};
    if (refuse != BusStatus::kOk) return {0, refuse};
    for (const CanFrame& f : frames) sent.push_back({iface, f});
    return {frames.size(), BusStatus::kOk};
  }
  std::size_t receive(std::span<RxFrame> out) noexcept override {
    std::size_t n = 0;
    while (n < out.size() && !inbox.empty()) {
      out[n++] = inbox.front();
      inbox.pop_front();
    }
    return n;
  }
  const BusCounters& counters(std::size_t) const noexcept override { return counters_; }

  //! Texts of the frames sent, in order.
  std::vector<std::string> sent_texts() const {
    std::vector<std::string> v;
    for (const auto& s : sent) v.push_back(text(s.second));
    return v;
  }

  std::vector<std::pair<std::size_t, CanFrame>> sent;
  std::deque<RxFrame> inbox;
  BusStatus refuse = BusStatus::kOk;  //!< status every send returns when not kOk

 private:
  std::vector<std::string> names_;
  BusCounters counters_{};
};

// --- CiA 402 device model --------------------------------------------------------------------

namespace sw402 {
// Statuswords as a drive sends them (with voltage-enabled / remote bits where they belong).
inline constexpr std::uint16_t kSwNotReady = 0x0000;
inline constexpr std::uint16_t kSwSod = 0x0250;
inline constexpr std::uint16_t kSwRtso = 0x0231;
inline constexpr std::uint16_t kSwSo = 0x0233;
inline constexpr std::uint16_t kSwOe = 0x0237;
inline constexpr std::uint16_t kSwQsa = 0x0217;
inline constexpr std::uint16_t kSwFra = 0x021F;
inline constexpr std::uint16_t kSwFault = 0x0218;

}  // namespace sw402

//! An independent CiA 402 device: decodes commands by their bit patterns (CiA 402 table 4),
//! quick stop option 2 (quick stop active → switch-on disabled after `qs_cycles`).
struct Device {
  std::uint16_t sw = sw402::kSwSod;
  std::uint16_t last_cw = 0;
  int qs_cycles = 2;
  int qs_left = 0;
  void apply(std::uint16_t cw) {
    const bool edge = (cw & 0x80) != 0 && (last_cw & 0x80) == 0;
    last_cw = cw;
    using canopen::DriveState;
    const DriveState s = canopen::decode_statusword(sw);
    if (s == DriveState::kFault) {
      if (edge) sw = sw402::kSwSod;
      return;
    }
    if (s == DriveState::kFaultReactionActive || s == DriveState::kNotReadyToSwitchOn) return;
    if (s == DriveState::kQuickStopActive) {
      if ((cw & 0x02) == 0)
        sw = sw402::kSwSod;  // disable voltage (12)
      else if (--qs_left <= 0)
        sw = sw402::kSwSod;
      return;
    }
    if ((cw & 0x02) == 0) {  // disable voltage: 7, 9, 10
      sw = sw402::kSwSod;
    } else if ((cw & 0x06) == 0x02) {  // quick stop: 7, 10 / 11
      if (s == DriveState::kOperationEnabled) {
        sw = sw402::kSwQsa;
        qs_left = qs_cycles;
      } else {
        sw = sw402::kSwSod;
      }
    } else if ((cw & 0x07) == 0x06) {  // shutdown: 2, 6, 8
      sw = sw402::kSwRtso;
    } else if ((cw & 0x0F) == 0x07) {  // switch on: 3 / disable operation: 5
      if (s == DriveState::kReadyToSwitchOn || s == DriveState::kOperationEnabled)
        sw = sw402::kSwSo;
    } else if ((cw & 0x0F) == 0x0F) {  // enable operation: 4 (3+4 not supported)
      if (s == DriveState::kSwitchedOn) sw = sw402::kSwOe;
    }
  }
};

inline constexpr std::uint32_t key(std::uint16_t index, std::uint8_t sub) {
  return (static_cast<std::uint32_t>(index) << 8) | sub;
}

//! A scripted CANopen node on a SimPort: an SDO server over a map object dictionary, NMT and
//! heartbeats. Call step(now) after every advance of the network (sim_clock does).
class ScriptedNode {
 public:
  ScriptedNode(SimNetwork& net, std::size_t bus, std::uint8_t node)
      : port(net.attach(port_config(bus))), node_(node) {}

  // --- object dictionary ----------------------------------------------------------------
  void set(std::uint16_t index, std::uint8_t sub, std::vector<std::uint8_t> bytes) {
    od[key(index, sub)] = std::move(bytes);
  }
  template <class T>
  void set_value(std::uint16_t index, std::uint8_t sub, T v) {
    std::vector<std::uint8_t> b(sizeof(T));
    for (std::size_t i = 0; i < sizeof(T); ++i)
      b[i] = static_cast<std::uint8_t>(static_cast<std::uint64_t>(v) >> (8 * i));
    set(index, sub, b);
  }
  std::uint64_t value(std::uint16_t index, std::uint8_t sub) const {
    const auto& b = od.at(key(index, sub));
    std::uint64_t v = 0;
    for (std::size_t i = 0; i < b.size() && i < 8; ++i) v |= std::uint64_t{b[i]} << (8 * i);
    return v;
  }

  std::map<std::uint32_t, std::vector<std::uint8_t>> od;
  //! Objects that may be written though absent (created on write).
  bool create_on_write = true;
  //! Abort codes to answer with, per object, for reads / writes.
  std::map<std::uint32_t, std::uint32_t> abort_read, abort_write;
  //! Completed downloads in order: (index<<8|sub, bytes).
  std::vector<std::pair<std::uint32_t, std::vector<std::uint8_t>>> writes;
  //! Called after a download is stored (side effects of a drive).
  std::function<void(std::uint32_t key, const std::vector<std::uint8_t>&)> on_write;
  //! Called for every frame that is not SDO/NMT (SYNC, RPDO, ...).
  std::function<void(const RxFrame&, std::int64_t now_ns)> on_other;

  // --- misbehaviour knobs ---------------------------------------------------------------
  bool silent = false;                      //!< never answers SDO requests
  int silent_after_segments = -1;           //!< stops answering after this many segments
  int wrong_toggle_at_segment = -1;         //!< answers segment k (0-based) with a flipped toggle
  std::optional<std::uint8_t> force_byte0;  //!< answers every initiate with this byte 0
  bool wrong_multiplexer = false;           //!< answers initiates for index+1
  std::uint8_t short_length = 0;            //!< answers with this many bytes (0: 8)
  bool expedited_without_size = false;      //!< expedited upload responses with s = 0 (0x42)
  bool segmented_without_size = false;      //!< segmented upload responses with s = 0 (0x40)
  int size_lie = 0;                         //!< adds this to the size indicated for uploads
  int response_delay_steps = 0;             //!< answers that many steps late

  // --- NMT ------------------------------------------------------------------------------
  NmtState nmt_state = NmtState::kPreOperational;
  bool boot_up_on_reset = true;
  std::vector<canopen::NmtRequest> nmt_log;
  std::uint16_t heartbeat_ms() const {
    auto it = od.find(key(canopen::kProducerHeartbeat, 0));
    if (it == od.end() || it->second.size() < 2) return 0;
    return static_cast<std::uint16_t>(it->second[0] | (it->second[1] << 8));
  }

  //! SDO requests received, aborts included.
  std::vector<CanFrame> requests;
  std::vector<std::uint32_t> aborts_received;

  void step(std::int64_t now_ns) {
    std::array<RxFrame, 16> buf{};
    for (std::size_t n; (n = port.receive(buf)) > 0;)
      for (std::size_t i = 0; i < n; ++i) handle(buf[i], now_ns);
    // Delayed answers.
    for (auto it = delayed_.begin(); it != delayed_.end();) {
      if (--it->first <= 0) {
        send(it->second);
        it = delayed_.erase(it);
      } else {
        ++it;
      }
    }
    // Heartbeat producer.
    const std::uint16_t hb = heartbeat_ms();
    if (hb != 0 && nmt_state != NmtState::kBootUp) {
      const std::int64_t period = std::int64_t{hb} * 1'000'000;
      if (next_heartbeat_ns_ < 0) next_heartbeat_ns_ = now_ns + period;
      if (now_ns >= next_heartbeat_ns_) {
        send(canopen::heartbeat_frame(node_, nmt_state));
        next_heartbeat_ns_ += period;
      }
    } else {
      next_heartbeat_ns_ = -1;
    }
  }

  void send(const CanFrame& f) {
    const SendResult r = port.send(0, std::span<const CanFrame>(&f, 1));
    EXPECT_EQ(r.status, BusStatus::kOk) << "scripted node " << int(node_) << " could not send";
  }

  SimPort& port;

 private:
  static SimPortConfig port_config(std::size_t bus) {
    SimPortConfig c;
    c.buses = {bus};
    c.tx_capacity = 64;
    return c;
  }

  void handle(const RxFrame& r, std::int64_t now_ns) {
    const CanFrame& f = r.frame;
    canopen::NmtRequest nmt;
    if (canopen::decode_nmt(f, nmt)) {
      if (!canopen::nmt_addresses(nmt, node_)) return;
      nmt_log.push_back(nmt);
      const NmtState next = canopen::nmt_next_state(nmt_state, nmt.command);
      if (next == NmtState::kBootUp) {
        nmt_state = NmtState::kPreOperational;
        up_ = {};
        down_ = {};
        if (boot_up_on_reset) send(canopen::boot_up_frame(node_));
      } else {
        nmt_state = next;
      }
      return;
    }
    if (f.id == canopen::sdo_rx_id(node_) && !f.remote()) {
      handle_sdo(f);
      return;
    }
    if (on_other) on_other(r, now_ns);
  }

  void answer(CanFrame f) {
    if (short_length != 0) f.len = short_length;
    if (response_delay_steps > 0)
      delayed_.emplace_back(response_delay_steps, f);
    else
      send(f);
  }
  void abort(std::uint16_t index, std::uint8_t sub, std::uint32_t code) {
    answer(canopen::sdo_abort_frame(canopen::sdo_tx_id(node_), index, sub, code));
    up_ = {};
    down_ = {};
  }

  void handle_sdo(const CanFrame& f) {
    requests.push_back(f);
    const std::uint8_t b0 = f.data[0];
    const std::uint8_t cs = canopen::sdo_cs(b0);
    if (cs == canopen::kCcsAbort) {
      aborts_received.push_back(canopen::sdo_data_u32(f));
      up_ = {};
      down_ = {};
      return;
    }
    if (silent) return;
    const std::uint16_t index = canopen::sdo_index(f);
    const std::uint8_t sub = canopen::sdo_subindex(f);
    const std::uint16_t resp_index =
        wrong_multiplexer ? static_cast<std::uint16_t>(index + 1) : index;
    const std::uint32_t tx = canopen::sdo_tx_id(node_);
    switch (cs) {
      case canopen::kCcsInitiateUpload: {
        if (auto a = abort_read.find(key(index, sub)); a != abort_read.end())
          return abort(index, sub, a->second);
        auto it = od.find(key(index, sub));
        if (it == od.end()) return abort(index, sub, canopen::kAbortNoObject);
        const auto& d = it->second;
        if (d.size() >= 1 && d.size() <= 4) {
          std::uint32_t v = 0;
          for (std::size_t i = 0; i < d.size(); ++i) v |= std::uint32_t{d[i]} << (8 * i);
          std::uint8_t r0 = expedited_without_size
                                ? 0x42
                                : static_cast<std::uint8_t>(0x43 | ((4 - d.size()) << 2));
          if (force_byte0) r0 = *force_byte0;
          answer(canopen::sdo_frame(tx, r0, resp_index, sub, v));
          return;
        }
        up_ = Upload{d, 0, false, true, 0};
        std::uint8_t r0 = segmented_without_size ? 0x40 : 0x41;
        if (force_byte0) r0 = *force_byte0;
        answer(
            canopen::sdo_frame(tx, r0, resp_index, sub,
                               static_cast<std::uint32_t>(static_cast<int>(d.size()) + size_lie)));
        return;
      }
      case canopen::kCcsUploadSegment: {
        if (!up_.active) return abort(0, 0, canopen::kAbortCommand);
        const bool t = (b0 & 0x10) != 0;
        if (t != up_.toggle) return abort(0, 0, canopen::kAbortToggle);
        if (silent_after_segments >= 0 && up_.segment >= silent_after_segments) return;
        const std::size_t n = std::min<std::size_t>(7, up_.data.size() - up_.offset);
        const bool last = up_.offset + n == up_.data.size();
        bool tt = t;
        if (up_.segment == wrong_toggle_at_segment) tt = !tt;
        CanFrame r;
        r.id = tx;
        r.len = 8;
        r.data[0] = static_cast<std::uint8_t>((tt ? 0x10 : 0) | ((7 - n) << 1) | (last ? 1 : 0));
        for (std::size_t i = 0; i < n; ++i) r.data[1 + i] = up_.data[up_.offset + i];
        up_.offset += n;
        up_.toggle = !up_.toggle;
        ++up_.segment;
        if (last) up_.active = false;
        answer(r);
        return;
      }
      case canopen::kCcsInitiateDownload: {
        if (auto a = abort_write.find(key(index, sub)); a != abort_write.end())
          return abort(index, sub, a->second);
        if (!create_on_write && od.find(key(index, sub)) == od.end())
          return abort(index, sub, canopen::kAbortNoObject);
        const std::uint8_t r0 = force_byte0 ? *force_byte0 : std::uint8_t{0x60};
        if ((b0 & canopen::kSdoExpedited) != 0) {
          const std::size_t n = (b0 & canopen::kSdoSizeIndicated) != 0 ? 4U - ((b0 >> 2) & 3U) : 4U;
          std::vector<std::uint8_t> d(f.data.begin() + 4,
                                      f.data.begin() + 4 + static_cast<std::ptrdiff_t>(n));
          commit(key(index, sub), d);
          answer(canopen::sdo_frame(tx, r0, resp_index, sub, 0));
          return;
        }
        down_ = Download{key(index, sub), {}, canopen::sdo_data_u32(f), false, true, 0};
        answer(canopen::sdo_frame(tx, r0, resp_index, sub, 0));
        return;
      }
      case canopen::kCcsDownloadSegment: {
        if (!down_.active) return abort(0, 0, canopen::kAbortCommand);
        const bool t = (b0 & 0x10) != 0;
        if (t != down_.toggle) return abort(0, 0, canopen::kAbortToggle);
        if (silent_after_segments >= 0 && down_.segment >= silent_after_segments) return;
        const std::size_t n = 7U - ((b0 >> 1) & 7U);
        for (std::size_t i = 0; i < n; ++i) down_.data.push_back(f.data[1 + i]);
        bool tt = t;
        if (down_.segment == wrong_toggle_at_segment) tt = !tt;
        ++down_.segment;
        down_.toggle = !down_.toggle;
        CanFrame r;
        r.id = tx;
        r.len = 8;
        r.data[0] = static_cast<std::uint8_t>(0x20 | (tt ? 0x10 : 0));
        if ((b0 & 1) != 0) {
          down_.active = false;
          commit(down_.k, down_.data);
        }
        answer(r);
        return;
      }
      default:
        return abort(index, sub, canopen::kAbortCommand);
    }
  }

  void commit(std::uint32_t k, const std::vector<std::uint8_t>& d) {
    od[k] = d;
    writes.emplace_back(k, d);
    if (on_write) on_write(k, d);
  }

  struct Upload {
    std::vector<std::uint8_t> data;
    std::size_t offset = 0;
    bool toggle = false;
    bool active = false;
    int segment = 0;
  };
  struct Download {
    std::uint32_t k = 0;
    std::vector<std::uint8_t> data;
    std::uint32_t size = 0;
    bool toggle = false;
    bool active = false;
    int segment = 0;
  };

  std::uint8_t node_;
  Upload up_;
  Download down_;
  std::vector<std::pair<int, CanFrame>> delayed_;
  std::int64_t next_heartbeat_ns_ = -1;
};

}  // namespace ilcan::drivers::test_support
