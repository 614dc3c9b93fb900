#include "ilcan/sim/canopen_device.hpp"

#include <algorithm>
#include <cstdio>
#include <stdexcept>
#include <utility>

#include "ilcan/sim/emcy.hpp"

namespace ilcan::sim {
namespace co = ilcan::drivers::canopen;
using drivers::CanFrame;

namespace {

constexpr std::int64_t kNsPerMs = 1'000'000;

//! A frame handle() takes as SYNC: 0x080, classic data frame, no or a 1-byte counter.
bool is_sync(const CanFrame& f) noexcept {
  return f.id == co::kSyncId && f.len <= 1 && !f.error() && !f.remote() && !f.extended() &&
         !f.fd();
}

[[noreturn]] void config_error(const DeviceConfig& c, const std::string& what) {
  throw std::invalid_argument("CANopen device (node " + std::to_string(c.node_id) + "): " + what);
}

//! Saturating now + ms [ns].
std::int64_t after_ms(std::int64_t now, std::uint32_t ms) noexcept {
  const std::int64_t d = static_cast<std::int64_t>(ms) * kNsPerMs;
  return now > kNever - d ? kNever : now + d;
}

std::string hex32(std::uint32_t v) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "0x%08X", v);
  return buf;
}

}  // namespace

CanopenDevice::CanopenDevice(drivers::CanBus& bus, DeviceConfig config, DeviceApplication& app)
    : bus_(&bus), config_(std::move(config)), app_(&app), sdo_(od_, *this, config_.sdo_timeout_ns) {
  const DeviceConfig& c = config_;
  if (c.node_id < 1 || c.node_id > 127)
    config_error(c, "expected a node id in 1..127, found " + std::to_string(c.node_id));
  if (c.iface >= bus.interface_count()) {
    config_error(c, "expected an interface index below " + std::to_string(bus.interface_count()) +
                        ", found " + std::to_string(c.iface));
  }
  if (c.consumer_heartbeats < 1 || c.consumer_heartbeats > 8) {
    config_error(c, "expected 1..8 consumer heartbeat entries (0x1016), found " +
                        std::to_string(c.consumer_heartbeats));
  }
  if (c.max_mapped_objects < 1 || c.max_mapped_objects > kMaxMapEntries) {
    config_error(c, "expected a maximum of 1..8 mapped objects per PDO, found " +
                        std::to_string(c.max_mapped_objects));
  }
  if (c.sdo_timeout_ns <= 0) {
    config_error(c,
                 "expected a positive SDO timeout [ns], found " + std::to_string(c.sdo_timeout_ns));
  }
  const std::uint8_t n = c.node_id;
  using A = Access;
  using T = DataType;

  od_.add(
      ObjectSpec(co::kDeviceType, 0, T::kUnsigned32, A::kConst, "device type").init(c.device_type));
  error_register_obj_ = od_.add(
      ObjectSpec(co::kErrorRegister, 0, T::kUnsigned8, A::kReadOnly, "error register").map());
  od_.add(ObjectSpec(0x1005, 0, T::kUnsigned32, A::kConst, "COB-ID SYNC").init(co::kSyncId));
  od_.add(
      ObjectSpec(0x1008, 0, T::kVisibleString, A::kConst, "device name").init_text(c.device_name));
  od_.add(ObjectSpec(0x100A, 0, T::kVisibleString, A::kConst, "software version")
              .init_text(c.software_version));
  od_.add(ObjectSpec(0x1014, 0, T::kUnsigned32, A::kConst, "COB-ID EMCY").init(co::emcy_id(n)));
  od_.add(
      ObjectSpec(co::kConsumerHeartbeat, 0, T::kUnsigned8, A::kConst, "consumer heartbeat entries")
          .init(static_cast<std::int64_t>(c.consumer_heartbeats)));
  for (std::size_t i = 0; i < c.consumer_heartbeats; ++i) {
    consumer_obj_[i] =
        od_.add(ObjectSpec(co::kConsumerHeartbeat, static_cast<std::uint8_t>(i + 1), T::kUnsigned32,
                           A::kReadWrite, "consumer heartbeat time"));
  }
  heartbeat_obj_ = od_.add(ObjectSpec(co::kProducerHeartbeat, 0, T::kUnsigned16, A::kReadWrite,
                                      "producer heartbeat time [ms]")
                               .init(c.heartbeat_ms));
  heartbeat_ms_ = c.heartbeat_ms;
  od_.add(ObjectSpec(co::kIdentity, 0, T::kUnsigned8, A::kConst, "identity entries").init(4));
  od_.add(ObjectSpec(co::kIdentity, 1, T::kUnsigned32, A::kReadOnly, "vendor id")
              .init(c.identity.vendor_id));
  od_.add(ObjectSpec(co::kIdentity, 2, T::kUnsigned32, A::kReadOnly, "product code")
              .init(c.identity.product_code));
  od_.add(ObjectSpec(co::kIdentity, 3, T::kUnsigned32, A::kReadOnly, "revision")
              .init(c.identity.revision));
  od_.add(ObjectSpec(co::kIdentity, 4, T::kUnsigned32, A::kReadOnly, "serial number")
              .init(c.identity.serial));
  od_.add(ObjectSpec(0x1200, 0, T::kUnsigned8, A::kConst, "SDO server entries").init(2));
  od_.add(ObjectSpec(0x1200, 1, T::kUnsigned32, A::kConst, "COB-ID client to server")
              .init(co::sdo_rx_id(n)));
  od_.add(ObjectSpec(0x1200, 2, T::kUnsigned32, A::kConst, "COB-ID server to client")
              .init(co::sdo_tx_id(n)));

  for (int dir = 0; dir < 2; ++dir) {
    const bool rx = dir == 0;
    for (std::size_t k = 0; k < kPdoCount; ++k) {
      Pdo& p = rx ? rpdo_[k] : tpdo_[k];
      const PdoDefault& d = rx ? c.rpdo[k] : c.tpdo[k];
      const std::string what = std::string(rx ? "RPDO" : "TPDO") + std::to_string(k + 1);
      const int pn = static_cast<int>(k + 1);
      p.dir = rx ? PdoDirection::kReceive : PdoDirection::kTransmit;
      p.n = pn;
      const auto comm = static_cast<std::uint16_t>((rx ? co::kRpdoComm : co::kTpdoComm) + k);
      const auto map = static_cast<std::uint16_t>((rx ? co::kRpdoMapping : co::kTpdoMapping) + k);
      std::uint32_t cob = d.cob_id != 0 ? d.cob_id : (rx ? co::rpdo_id(pn, n) : co::tpdo_id(pn, n));
      if (!d.enabled) cob |= co::kPdoInvalid;
      if (!supported_transmission_type(d.transmission_type)) {
        config_error(c, what + ": expected transmission type 0..240, 254 or 255, found " +
                            std::to_string(d.transmission_type));
      }
      if (d.mapping.size() > kMaxMapEntries) {
        config_error(c, what + ": expected at most 8 mapping entries, found " +
                            std::to_string(d.mapping.size()));
      }
      od_.add(ObjectSpec(comm, 0, T::kUnsigned8, A::kConst, what + " highest subindex").init(5));
      p.cob_obj =
          od_.add(ObjectSpec(comm, 1, T::kUnsigned32, A::kReadWrite, what + " COB-ID").init(cob));
      p.type_obj =
          od_.add(ObjectSpec(comm, 2, T::kUnsigned8, A::kReadWrite, what + " transmission type")
                      .init(d.transmission_type));
      if (!rx) {
        od_.add(
            ObjectSpec(comm, 3, T::kUnsigned16, A::kReadWrite, what + " inhibit time [100 us]"));
      }
      p.event_obj = od_.add(ObjectSpec(comm, 5, T::kUnsigned16, A::kReadWrite,
                                       what + (rx ? " deadline [ms]" : " event timer [ms]"))
                                .init(d.event_timer_ms));
      p.count_obj =
          od_.add(ObjectSpec(map, 0, T::kUnsigned8, A::kReadWrite, what + " mapped objects")
                      .range(0, static_cast<std::int64_t>(kMaxMapEntries))
                      .init(static_cast<std::int64_t>(d.mapping.size())));
      for (std::size_t e = 0; e < kMaxMapEntries; ++e) {
        p.entry_obj[e] = od_.add(ObjectSpec(map, static_cast<std::uint8_t>(e + 1), T::kUnsigned32,
                                            A::kReadWrite, what + " mapping entry")
                                     .init(e < d.mapping.size() ? d.mapping[e] : 0));
      }
    }
  }
}

void CanopenDevice::finish_configuration() {
  for (int dir = 0; dir < 2; ++dir) {
    for (std::size_t k = 0; k < kPdoCount; ++k) {
      const bool rx = dir == 0;
      const PdoDefault& d = rx ? config_.rpdo[k] : config_.tpdo[k];
      const std::string what = std::string(rx ? "RPDO" : "TPDO") + std::to_string(k + 1);
      const PdoDirection pd = rx ? PdoDirection::kReceive : PdoDirection::kTransmit;
      if (d.mapping.size() > config_.max_mapped_objects) {
        config_error(config_, what + " default mapping: expected at most " +
                                  std::to_string(config_.max_mapped_objects) +
                                  " entries (max_mapped_objects), found " +
                                  std::to_string(d.mapping.size()));
      }
      std::size_t bits = 0;
      for (std::size_t e = 0; e < d.mapping.size(); ++e) {
        const std::uint32_t code =
            d.mapping[e] == 0 ? co::kAbortNoObject : check_mapping_entry(od_, pd, d.mapping[e]);
        if (code != 0) {
          config_error(config_, what + " default mapping entry " + std::to_string(e + 1) + " (" +
                                    hex32(d.mapping[e]) + "): expected a mappable object, found " +
                                    std::string(co::sdo_abort_text(code)));
        }
        bits += d.mapping[e] & 0xFFU;
      }
      if (bits > kMaxPdoBits) {
        config_error(config_, what + " default mapping: expected at most 64 bits, found " +
                                  std::to_string(bits));
      }
    }
  }
  for (Pdo& p : rpdo_) rebuild_pdo(p);
  for (Pdo& p : tpdo_) rebuild_pdo(p);
  rebuild_consumers();
}

// --- Cyclic ------------------------------------------------------------------------------------

void CanopenDevice::step(std::int64_t now_ns) noexcept {
  now_ = std::max(now_, now_ns);
  if (!powered_) {
    drain();
    return;
  }
  if (!booted_) boot(BootKind::kPowerOn);
  app_->advance(now_);
  // The frames left from the last step first, then the bus until a short batch (it is empty),
  // stopping before a second SYNC (file comment): the rest stays in rx_ for the next step.
  bool read = true;  // this step may still receive from the bus
  bool synced = false;
  for (;;) {
    if (rx_next_ == rx_count_) {
      if (!read) break;
      rx_count_ = bus_->receive(rx_);
      rx_next_ = 0;
      read = rx_count_ == rx_.size();
      if (rx_count_ == 0) break;
    }
    const drivers::RxFrame& r = rx_[rx_next_];
    if (r.tx_echo || r.iface != config_.iface) {
      ++rx_next_;
      continue;
    }
    if (is_sync(r.frame) && (synced || stats_.syncs >= sync_limit_)) break;
    ++rx_next_;
    ++stats_.rx_frames;
    if (!powered_) continue;  // a frame may not power the node off, but stay safe
    const std::uint64_t syncs = stats_.syncs;
    handle(r.frame);
    synced = synced || stats_.syncs != syncs;
  }
  run_timers();
}

std::int64_t CanopenDevice::next_wakeup_ns() const noexcept {
  if (!powered_) return kNever;
  if (!booted_) return now_;
  std::int64_t t = std::min({sdo_.deadline_ns(), app_->app_wakeup_ns(), late_sdo_ns_});
  if (heartbeat_ms() > 0) t = std::min(t, heartbeat_next_ns_);  // silent too: keeps the phase
  for (const Consumer& c : consumers_)
    if (c.active && c.deadline_ns < kNever) t = std::min(t, c.deadline_ns + 1);
  if (nmt_ == NmtState::kOperational) {
    for (const Pdo& p : tpdo_)
      if (p.usable && p.type >= 254) t = std::min(t, p.next_event_ns);
    for (const Pdo& p : rpdo_)
      if (p.deadline_ns < kNever) t = std::min(t, p.deadline_ns + 1);
  }
  return t;
}

void CanopenDevice::drain() noexcept {
  rx_next_ = rx_count_ = 0;
  while (bus_->receive(rx_) == rx_.size()) {
  }
}

bool CanopenDevice::send(std::uint32_t id, const std::uint8_t* data, std::size_t len) noexcept {
  if (faults_.mute) return false;
  const CanFrame f = CanFrame::classic(id, data, len);
  const drivers::SendResult r = bus_->send(config_.iface, std::span<const CanFrame>(&f, 1));
  if (r.sent == 1) {
    ++stats_.tx_frames;
    return true;
  }
  ++stats_.tx_failed;
  return false;
}

void CanopenDevice::boot(BootKind kind) noexcept {
  ++stats_.boots;
  nmt_ = NmtState::kBootUp;  // initialisation: no EMCY, no PDO until pre-operational
  sdo_.reset();
  if (kind == BootKind::kPowerOn) drain();  // what came while off never reached the node
  if (kind == BootKind::kResetCommunication) {
    od_.restore_defaults(0x1000, 0x1FFF);
    update_error_register();  // the application's errors are still there
  } else {
    error_count_ = 0;  // the application starts over
    od_.restore_defaults(0x0000, 0xFFFF);
    app_->reset_application(now_);
  }
  heartbeat_ms_ = static_cast<std::uint16_t>(od_.get(heartbeat_obj_));
  for (Pdo& p : rpdo_) {
    rebuild_pdo(p);
    p.pending = false;
    p.length_error = false;
    p.deadline_ns = kNever;
    p.timed_out = false;
  }
  for (Pdo& p : tpdo_) rebuild_pdo(p);
  rebuild_consumers();
  booted_ = true;
  const std::uint8_t boot_up = static_cast<std::uint8_t>(NmtState::kBootUp);
  send(co::heartbeat_id(config_.node_id), &boot_up, 1);
  const std::uint16_t ms = heartbeat_ms();
  heartbeat_next_ns_ = ms > 0 ? after_ms(now_, ms) : kNever;
  set_nmt(NmtState::kPreOperational);
  app_->booted(now_);
}

void CanopenDevice::set_nmt(NmtState s) noexcept {
  if (s == nmt_) return;
  if (nmt_ == NmtState::kOperational) {
    for (Pdo& p : rpdo_) {
      p.pending = false;
      p.deadline_ns = kNever;  // deadline monitoring resumes with the first RPDO in operational
    }
  }
  nmt_ = s;
  if (s == NmtState::kStopped) sdo_.reset();
  if (s == NmtState::kOperational) reset_tpdo_timers();
  app_->nmt_changed(s, now_);
}

void CanopenDevice::reset_tpdo_timers() noexcept {
  for (Pdo& p : tpdo_) {
    p.sync_count = 0;
    p.sent_once = false;
    const auto ms = static_cast<std::uint32_t>(od_.get(p.event_obj));
    p.next_event_ns = (p.type >= 254 && ms > 0) ? after_ms(now_, ms) : kNever;
  }
}

void CanopenDevice::handle(const CanFrame& f) noexcept {
  if (f.error() || f.remote() || f.extended() || f.fd()) {
    ++stats_.ignored_frames;
    return;
  }
  const std::uint32_t id = f.id;
  const std::uint8_t n = config_.node_id;
  if (id == co::kNmtId) return on_nmt(f);
  if (id == co::kSyncId) {
    if (f.len > 1) {  // SYNC carries nothing or a 1-byte counter
      ++stats_.ignored_frames;
      return;
    }
    return on_sync();
  }
  if (id == co::sdo_rx_id(n)) return on_sdo(f);
  if (id > co::heartbeat_id(0) && id <= co::heartbeat_id(127)) {
    if (f.len >= 1) on_heartbeat(static_cast<std::uint8_t>(id - co::heartbeat_id(0)));
    return;
  }
  for (Pdo& p : rpdo_) {
    if (p.usable && p.can_id == id) {
      if (nmt_ == NmtState::kOperational) {
        on_rpdo(p, f);
      } else {
        ++stats_.ignored_frames;
      }
      return;
    }
  }
  ++stats_.ignored_frames;
}

void CanopenDevice::on_nmt(const CanFrame& f) noexcept {
  if (f.len != 2 || (f.data[1] != 0 && f.data[1] != config_.node_id)) {
    ++stats_.ignored_frames;
    return;
  }
  ++stats_.nmt_commands;
  switch (static_cast<co::NmtCommand>(f.data[0])) {
    case co::NmtCommand::kStart:
      set_nmt(NmtState::kOperational);
      break;
    case co::NmtCommand::kStop:
      set_nmt(NmtState::kStopped);
      break;
    case co::NmtCommand::kPreOperational:
      set_nmt(NmtState::kPreOperational);
      break;
    case co::NmtCommand::kResetNode:
      boot(BootKind::kResetNode);
      break;
    case co::NmtCommand::kResetCommunication:
      boot(BootKind::kResetCommunication);
      break;
    default:
      ++stats_.ignored_frames;
      break;
  }
}

void CanopenDevice::on_sync() noexcept {
  ++stats_.syncs;
  if (nmt_ != NmtState::kOperational) return;
  const bool transmit = app_->before_tpdo(now_);
  for (Pdo& p : tpdo_) {
    if (!transmit || !p.usable || p.type > 240) continue;
    if (p.type == 0) {  // acyclic synchronous: at SYNC, when the data changed
      std::array<std::uint8_t, 8> now_data{};
      pack_tpdo(p, now_data);
      if (!p.sent_once || now_data != p.data) send_tpdo(p);
      continue;
    }
    if (++p.sync_count >= p.type) {
      p.sync_count = 0;
      send_tpdo(p);
    }
  }
  for (Pdo& p : rpdo_) {
    if (p.usable && p.type <= 240 && p.pending) {
      p.pending = false;
      apply_rpdo(p, p.data.data());
    }
  }
  app_->after_sync(now_);
}

void CanopenDevice::on_sdo(const CanFrame& f) noexcept {
  if (nmt_ == NmtState::kStopped || f.len != 8) {
    ++stats_.ignored_frames;
    return;
  }
  if (faults_.sdo_silent) return;
  if (faults_.sdo_drop > 0) {
    --faults_.sdo_drop;
    return;
  }
  SdoPayload r{};
  if (!sdo_.on_request(std::span<const std::uint8_t, 8>(f.data.data(), 8), now_, r)) return;
  if (faults_.sdo_late > 0 && late_sdo_ns_ == kNever) {
    --faults_.sdo_late;
    late_sdo_ = r;
    late_sdo_ns_ = now_ + faults_.sdo_late_ns;
    return;
  }
  send(co::sdo_tx_id(config_.node_id), r.data(), r.size());
}

void CanopenDevice::on_heartbeat(std::uint8_t node) noexcept {
  for (Consumer& c : consumers_) {
    if (c.node != node || c.ms == 0) continue;
    c.active = true;
    c.deadline_ns = after_ms(now_, c.ms);
    if (c.lost) {
      c.lost = false;
      app_->heartbeat_resumed(node, now_);
    }
  }
}

void CanopenDevice::on_rpdo(Pdo& p, const CanFrame& f) noexcept {
  ++stats_.rpdos_received;
  if (f.len != p.length) {
    ++stats_.rpdo_length_errors;
    const std::uint16_t code = f.len < p.length ? emcy::kPdoLength : emcy::kPdoLengthExceeded;
    const std::uint16_t other = f.len < p.length ? emcy::kPdoLengthExceeded : emcy::kPdoLength;
    if (p.length_error) clear_error(other);  // the other length error ended
    p.length_error = true;
    raise_error(code);  // once: an active error is not sent again
    if (f.len < p.length) return;  // not processed
  } else if (p.length_error) {
    p.length_error = false;
    bool other_bad = false;  // another RPDO may still have its length error
    for (const Pdo& q : rpdo_) other_bad = other_bad || (&q != &p && q.length_error);
    if (!other_bad) {
      clear_error(emcy::kPdoLength);
      clear_error(emcy::kPdoLengthExceeded);
    }
  }
  if (p.deadline_ms > 0) p.deadline_ns = after_ms(now_, p.deadline_ms);
  if (p.timed_out) {
    p.timed_out = false;
    app_->rpdo_resumed(p.n, now_);
  }
  if (p.type >= 254) {
    apply_rpdo(p, f.data.data());
    return;
  }
  std::copy_n(f.data.data(), p.length, p.data.data());
  p.pending = true;
}

void CanopenDevice::apply_rpdo(Pdo& p, const std::uint8_t* data) noexcept {
  std::size_t offset = 0;
  for (std::size_t i = 0; i < p.count; ++i) {
    const ObjectId id = p.ids[i];
    const std::span<const std::uint8_t> value(data + offset, p.sizes[i]);
    offset += p.sizes[i];
    if (id == kNoObject) continue;  // dummy entry
    if (od_.validate(id, value) != 0 || app_->check_write(id, value) != 0) continue;
    od_.store(id, value);
    app_->written(id, now_);
  }
  ++stats_.rpdos_applied;
}

std::size_t CanopenDevice::pack_tpdo(const Pdo& p,
                                     std::array<std::uint8_t, 8>& out) const noexcept {
  out.fill(0);
  std::size_t offset = 0;
  for (std::size_t i = 0; i < p.count; ++i) {
    const std::span<const std::uint8_t> b = od_.bytes(p.ids[i]);
    std::copy_n(b.data(), std::min<std::size_t>(b.size(), p.sizes[i]), out.data() + offset);
    offset += p.sizes[i];
  }
  return offset;
}

void CanopenDevice::send_tpdo(Pdo& p) noexcept {
  std::array<std::uint8_t, 8> data{};
  std::size_t len = pack_tpdo(p, data);
  const int forced = faults_.tpdo_length[static_cast<std::size_t>(p.n - 1)];
  if (forced >= 0) len = static_cast<std::size_t>(std::min(forced, 8));
  p.data = data;
  p.sent_once = true;
  if (send(p.can_id, data.data(), len)) ++stats_.tpdos_sent;
}

bool CanopenDevice::request_tpdo(int n) noexcept {
  if (n < 1 || n > static_cast<int>(kPdoCount) || nmt_ != NmtState::kOperational) return false;
  Pdo& p = tpdo_[static_cast<std::size_t>(n - 1)];
  if (!p.usable || p.type < 254) return false;
  send_tpdo(p);
  return true;
}

void CanopenDevice::run_timers() noexcept {
  SdoPayload r{};
  if (sdo_.on_timer(now_, r)) send(co::sdo_tx_id(config_.node_id), r.data(), r.size());
  if (late_sdo_ns_ != kNever && now_ >= late_sdo_ns_) {
    late_sdo_ns_ = kNever;
    send(co::sdo_tx_id(config_.node_id), late_sdo_.data(), late_sdo_.size());
  }

  const std::uint16_t ms = heartbeat_ms();
  if (ms > 0 && now_ >= heartbeat_next_ns_) {
    if (!faults_.heartbeat_silent) {
      const auto state = static_cast<std::uint8_t>(nmt_);
      if (send(co::heartbeat_id(config_.node_id), &state, 1)) ++stats_.heartbeats_sent;
    }
    heartbeat_next_ns_ = after_ms(heartbeat_next_ns_, ms);
    if (heartbeat_next_ns_ <= now_) heartbeat_next_ns_ = after_ms(now_, ms);  // fell behind
  }

  // A consumer is judged only when the device caught up with what it received: a heartbeat
  // may wait in the batch behind a SYNC of a backlog (one SYNC per step).
  for (Consumer& c : consumers_) {
    if (!c.active || now_ <= c.deadline_ns || rx_buffered()) continue;
    c.active = false;  // monitoring resumes with the next heartbeat heard
    c.lost = true;
    ++stats_.heartbeats_lost;
    app_->heartbeat_lost(c.node, now_);
  }

  if (nmt_ == NmtState::kOperational) {
    // Like the consumers: an RPDO may wait in the batch behind a SYNC of a backlog.
    for (Pdo& p : rpdo_) {
      if (p.deadline_ns == kNever || now_ <= p.deadline_ns || rx_buffered()) continue;
      p.deadline_ns = kNever;  // monitoring resumes with the next RPDO
      p.timed_out = true;
      ++stats_.rpdo_timeouts;
      app_->rpdo_timeout(p.n, now_);
      if (nmt_ != NmtState::kOperational) break;  // the application may have changed it
    }
  }
  if (nmt_ == NmtState::kOperational) {
    for (Pdo& p : tpdo_) {
      if (!p.usable || p.type < 254 || now_ < p.next_event_ns) continue;
      send_tpdo(p);
      const auto ev = static_cast<std::uint32_t>(od_.get(p.event_obj));
      p.next_event_ns = after_ms(p.next_event_ns, ev);
      if (p.next_event_ns <= now_) p.next_event_ns = after_ms(now_, ev);
    }
  }
}

// --- Dictionary writes -------------------------------------------------------------------------

std::uint32_t CanopenDevice::sdo_write(ObjectId id, std::span<const std::uint8_t> value) noexcept {
  if (const std::uint32_t code = od_.validate(id, value); code != 0) return code;
  const std::uint16_t index = od_.spec(id).index;
  const bool comm = index >= 0x1000 && index <= 0x1FFF;
  const std::uint32_t code = comm ? check_comm_write(id, value) : app_->check_write(id, value);
  if (code != 0) return code;
  od_.store(id, value);
  if (comm) {
    comm_written(id);
  } else {
    app_->written(id, now_);
  }
  return 0;
}

CanopenDevice::Pdo* CanopenDevice::pdo_of_object(std::uint16_t index) noexcept {
  return const_cast<Pdo*>(std::as_const(*this).pdo_of_object(index));
}

const CanopenDevice::Pdo* CanopenDevice::pdo_of_object(std::uint16_t index) const noexcept {
  const auto in = [index](std::uint16_t base) { return index >= base && index < base + kPdoCount; };
  if (in(co::kRpdoComm)) return &rpdo_[index - co::kRpdoComm];
  if (in(co::kRpdoMapping)) return &rpdo_[index - co::kRpdoMapping];
  if (in(co::kTpdoComm)) return &tpdo_[index - co::kTpdoComm];
  if (in(co::kTpdoMapping)) return &tpdo_[index - co::kTpdoMapping];
  return nullptr;
}

std::uint32_t CanopenDevice::check_comm_write(ObjectId id,
                                              std::span<const std::uint8_t> value) const noexcept {
  const ObjectSpec& s = od_.spec(id);
  const auto v = static_cast<std::uint32_t>(decode_integer(s.type, value));
  if (s.index == co::kConsumerHeartbeat && s.sub >= 1) {
    const auto node = static_cast<std::uint8_t>((v >> 16) & 0xFFU);
    const auto ms = static_cast<std::uint16_t>(v & 0xFFFFU);
    if ((v >> 24) != 0) return co::kAbortValueRange;
    if (ms == 0) return 0;  // entry off
    if (node < 1 || node > 127) return co::kAbortParamIncompatible;
    for (std::size_t i = 0; i < config_.consumer_heartbeats; ++i) {
      if (consumer_obj_[i] == id) continue;
      const auto other = static_cast<std::uint32_t>(od_.get(consumer_obj_[i]));
      if ((other & 0xFFFFU) != 0 && ((other >> 16) & 0xFFU) == node)
        return co::kAbortParamIncompatible;
    }
    return 0;
  }
  const Pdo* p = pdo_of_object(s.index);
  if (p == nullptr) return 0;
  const bool comm_obj =
      s.index < co::kRpdoMapping || (s.index >= co::kTpdoComm && s.index < co::kTpdoMapping);
  if (comm_obj) {
    if (s.sub == 1) {  // COB-ID
      if ((v & 0x20000000U) != 0 || (v & 0x1FFFF800U) != 0) return co::kAbortValueRange;
      const bool valid = (v & co::kPdoInvalid) == 0;
      const std::uint32_t can_id = v & 0x7FFU;
      if (valid && restricted_can_id(can_id)) return co::kAbortValueRange;
      // Bits 0..29 of a valid PDO are fixed, also in the write that sets bit 31 (CiA 301).
      const auto cur = static_cast<std::uint32_t>(od_.get(p->cob_obj));
      if (p->valid && (v & 0x3FFFFFFFU) != (cur & 0x3FFFFFFFU)) return co::kAbortValueRange;
      return 0;
    }
    if (s.sub == 2) {
      return supported_transmission_type(static_cast<std::uint8_t>(v))
                 ? 0U
                 : std::uint32_t{co::kAbortValueRange};
    }
    return 0;
  }
  // Mapping object: only while the PDO is not valid.
  if (p->valid) return co::kAbortDeviceState;
  if (s.sub == 0) {
    if (v > config_.max_mapped_objects) return co::kAbortMappingLength;  // vendor limit
    std::array<std::uint32_t, kMaxMapEntries> entries{};
    for (std::size_t i = 0; i < v && i < kMaxMapEntries; ++i)
      entries[i] = static_cast<std::uint32_t>(od_.get(p->entry_obj[i]));
    return check_mapping(od_, p->dir, std::span<const std::uint32_t>(entries.data(), v));
  }
  if (od_.get(p->count_obj) != 0) return co::kAbortDeviceState;
  return check_mapping_entry(od_, p->dir, v);
}

void CanopenDevice::comm_written(ObjectId id) noexcept {
  const ObjectSpec& s = od_.spec(id);
  if (id == heartbeat_obj_) {
    heartbeat_ms_ = static_cast<std::uint16_t>(od_.get(heartbeat_obj_));
    const std::uint16_t ms = heartbeat_ms();
    heartbeat_next_ns_ = ms > 0 ? after_ms(now_, ms) : kNever;
    return;
  }
  if (s.index == co::kConsumerHeartbeat) {
    rebuild_consumers();
    return;
  }
  if (Pdo* p = pdo_of_object(s.index)) {
    const bool was_valid = p->valid;
    rebuild_pdo(*p);
    if (p->dir == PdoDirection::kReceive) {
      p->pending = false;
      p->deadline_ns = kNever;  // a new configuration: monitoring starts with the next RPDO
      p->timed_out = false;
    } else if (!was_valid || s.sub == 2 || s.sub == 5) {
      p->sync_count = 0;
      p->sent_once = false;
      const auto ms = static_cast<std::uint32_t>(od_.get(p->event_obj));
      p->next_event_ns = (p->type >= 254 && ms > 0) ? after_ms(now_, ms) : kNever;
    }
  }
}

void CanopenDevice::rebuild_pdo(Pdo& p) noexcept {
  const auto cob = static_cast<std::uint32_t>(od_.get(p.cob_obj));
  p.valid = (cob & co::kPdoInvalid) == 0;
  p.can_id = cob & 0x7FFU;
  p.type = static_cast<std::uint8_t>(od_.get(p.type_obj));
  if (p.dir == PdoDirection::kReceive)
    p.deadline_ms = static_cast<std::uint16_t>(od_.get(p.event_obj));
  p.count = static_cast<std::uint8_t>(std::min<std::int64_t>(od_.get(p.count_obj), kMaxMapEntries));
  bool ok = p.count > 0;
  std::size_t len = 0;
  for (std::size_t i = 0; i < p.count; ++i) {
    const MappingEntry e = decode_mapping(static_cast<std::uint32_t>(od_.get(p.entry_obj[i])));
    const std::uint8_t dummy = dummy_bits(e.index);
    p.ids[i] = dummy != 0 ? kNoObject : od_.find(e.index, e.sub);
    if (dummy == 0 && p.ids[i] == kNoObject) ok = false;
    if (e.bits % 8 != 0) ok = false;
    p.sizes[i] = static_cast<std::uint8_t>(e.bits / 8);
    len += p.sizes[i];
  }
  if (len > 8) ok = false;
  p.length = static_cast<std::uint8_t>(std::min<std::size_t>(len, 8));
  p.usable = p.valid && ok;
}

void CanopenDevice::rebuild_consumers() noexcept {
  for (std::size_t i = 0; i < consumers_.size(); ++i) {
    Consumer& c = consumers_[i];
    const auto v = i < config_.consumer_heartbeats
                       ? static_cast<std::uint32_t>(od_.get(consumer_obj_[i]))
                       : 0U;
    const auto node = static_cast<std::uint8_t>((v >> 16) & 0xFFU);
    const auto ms = static_cast<std::uint16_t>(v & 0xFFFFU);
    if (node != c.node || ms != c.ms) c.active = false;
    c.node = node;
    c.ms = ms;
    if (ms == 0) c.active = false;
  }
}

// --- Services ----------------------------------------------------------------------------------

bool CanopenDevice::send_emcy(std::uint16_t code) noexcept {
  if (!powered_ || (nmt_ != NmtState::kPreOperational && nmt_ != NmtState::kOperational))
    return false;
  const std::uint8_t d[8] = {static_cast<std::uint8_t>(code & 0xFFU),
                             static_cast<std::uint8_t>(code >> 8),
                             error_register(),
                             0,
                             0,
                             0,
                             0,
                             0};
  if (!send(co::emcy_id(config_.node_id), d, 8)) return false;
  ++stats_.emcy_sent;
  return true;
}

void CanopenDevice::update_error_register() noexcept {
  std::uint8_t reg = 0;
  for (std::size_t i = 0; i < error_count_; ++i) reg |= emcy::register_for(errors_[i]);
  od_.set(error_register_obj_, reg);
}

bool CanopenDevice::error_active(std::uint16_t code) const noexcept {
  for (std::size_t i = 0; i < error_count_; ++i)
    if (errors_[i] == code) return true;
  return false;
}

bool CanopenDevice::raise_error(std::uint16_t code) noexcept {
  if (code == emcy::kNoError || error_active(code)) return false;
  if (error_count_ < errors_.size()) errors_[error_count_++] = code;
  update_error_register();
  return send_emcy(code);
}

bool CanopenDevice::clear_error(std::uint16_t code) noexcept {
  for (std::size_t i = 0; i < error_count_; ++i) {
    if (errors_[i] != code) continue;
    errors_[i] = errors_[--error_count_];
    update_error_register();
    return send_emcy(emcy::kNoError);
  }
  return false;
}

std::uint8_t CanopenDevice::error_register() const noexcept {
  return static_cast<std::uint8_t>(od_.get(error_register_obj_));
}

void CanopenDevice::set_power(bool on) noexcept {
  if (on == powered_) return;
  powered_ = on;
  booted_ = false;
  sdo_.reset();
  if (!on) nmt_ = NmtState::kUnknown;
}

}  // namespace ilcan::sim
