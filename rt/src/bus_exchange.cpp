#include "ilcan/rt/bus_exchange.hpp"

#include <cstdio>
#include <stdexcept>
#include <string>

#include "ilcan/drivers/canopen.hpp"
#include "ilcan/drivers/emcy.hpp"
#include "ilcan/drivers/error_frame.hpp"
#include "ilcan/drivers/pdo.hpp"

namespace ilcan::rt {

namespace co = drivers::canopen;

BusExchange::BusExchange(const config::RobotConfig& cfg, drivers::CanBus& bus,
                         std::vector<std::size_t> bus_iface, std::uint32_t heartbeat_timeout_ms)
    : bus_(bus), directory_(make_frame_directory(cfg)), heartbeats_(cfg.joints.size() + 1) {
  if (cfg.joints.size() > kMaxJoints)
    throw std::invalid_argument("bus exchange: at most " + std::to_string(kMaxJoints) +
                                " joints on the real-time path, " + cfg.source + " has " +
                                std::to_string(cfg.joints.size()));
  if (cfg.buses.size() > kMaxBuses)
    throw std::invalid_argument("bus exchange: at most " + std::to_string(kMaxBuses) +
                                " buses, " + cfg.source + " has " +
                                std::to_string(cfg.buses.size()));
  if (bus_iface.empty())
    for (std::size_t b = 0; b < cfg.buses.size(); ++b) bus_iface.push_back(b);
  if (bus_iface.size() != cfg.buses.size())
    throw std::invalid_argument("bus exchange: " + std::to_string(bus_iface.size()) +
                                " interface(s) given for " + std::to_string(cfg.buses.size()) +
                                " configured bus(es)");
  n_joints_ = cfg.joints.size();
  n_buses_ = cfg.buses.size();
  bus_of_iface_.fill(kMaxBuses);
  for (std::size_t b = 0; b < n_buses_; ++b) {
    if (bus_iface[b] >= bus.interface_count() || bus_iface[b] >= bus_of_iface_.size())
      throw std::invalid_argument("bus exchange: bus '" + cfg.buses[b].name +
                                  "' mapped to interface " + std::to_string(bus_iface[b]) +
                                  ", the bus object has " +
                                  std::to_string(bus.interface_count()));
    iface_of_bus_[b] = bus_iface[b];
    bus_of_iface_[bus_iface[b]] = b;
  }
  const std::int64_t hb_ns = static_cast<std::int64_t>(heartbeat_timeout_ms) * 1'000'000;
  for (std::size_t j = 0; j < n_joints_; ++j) {
    node_[j] = cfg.joints[j].node;
    joint_bus_[j] = cfg.bus_index(cfg.joints[j].bus);
    rpdo_[j] = co::encode_drive_rpdo1(node_[j], {});
    if (cfg.buses[joint_bus_[j]].fd_data_bitrate != 0) {
      rpdo_[j].flags |= drivers::kFd;
      rpdo_[j].fd_flags = drivers::kBrs;
    }
    if (hb_ns > 0) heartbeats_.add(iface_of_bus_[joint_bus_[j]], node_[j], hb_ns);
  }
  if (cfg.imu) {
    has_imu_ = true;
    imu_node_ = cfg.imu->node;
    imu_bus_ = cfg.bus_index(cfg.imu->bus);
    if (hb_ns > 0) heartbeats_.add(iface_of_bus_[imu_bus_], imu_node_, hb_ns);
  }
}

void BusExchange::push(const BusEvent& e) noexcept {
  if (n_events_ < events_.size()) {
    events_[n_events_++] = e;
  } else {
    ++events_dropped_;
    ++dropped_last_;
  }
}

void BusExchange::on_frame(const drivers::RxFrame& rx, std::size_t b) noexcept {
  const drivers::CanFrame& f = rx.frame;
  const auto bus8 = static_cast<std::uint8_t>(b);
  if (f.error()) {
    const drivers::ErrorFrameInfo info = drivers::decode_error_frame(f);
    push({BusEventKind::kErrorFrame, kNoDevice, bus8, f.id, info.classes,
          (static_cast<std::int64_t>(info.ctrl) << 16) |
              (static_cast<std::int64_t>(info.tx_errors) << 8) | info.rx_errors,
          cycle_});
    return;
  }
  const FrameKey k = directory_.lookup(b, f.id, f.extended());
  switch (k.role) {
    case FrameRole::kDriveTpdo1: {
      co::DriveTpdo1 p;
      if (co::decode_drive_tpdo1(f, p) != co::PdoStatus::kOk) {
        push({BusEventKind::kPdoLength, k.device, bus8, f.id, f.len,
              co::kDriveTpdo1Mapping.length(), cycle_});
        return;
      }
      JointFeedback& jf = joints_[k.device];
      jf.statusword = p.statusword;
      jf.position = p.position;
      jf.torque = p.torque;
      jf.t_ns = rx.t_ns;
      jf.fresh = true;
      return;
    }
    case FrameRole::kDriveTpdo2: {
      co::DriveTpdo2 p;
      if (co::decode_drive_tpdo2(f, p) != co::PdoStatus::kOk) {
        push({BusEventKind::kPdoLength, k.device, bus8, f.id, f.len,
              co::kDriveTpdo2Mapping.length(), cycle_});
        return;
      }
      joints_[k.device].velocity = p.velocity;
      return;
    }
    case FrameRole::kImuAccel:
    case FrameRole::kImuGyro: {
      co::ImuTpdo p;
      if (co::decode_imu_tpdo(f, p) != co::PdoStatus::kOk) {
        push({BusEventKind::kPdoLength, kImuDevice, bus8, f.id, f.len,
              co::kImuTpdo1Mapping.length(), cycle_});
        return;
      }
      if (k.role == FrameRole::kImuAccel) {
        if (imu_.seen) {
          const std::uint16_t step = static_cast<std::uint16_t>(p.counter - imu_.counter);
          if (step == 0) {
            // The same sample again (a frozen IMU, a duplicated frame): not a new sample, so
            // the IMU counts as missing this cycle (kImuLost after feedback_timeout_cycles).
            ++imu_.repeats;
            push({BusEventKind::kImuGap, kImuDevice, bus8, f.id, 0, 0, cycle_});
            return;
          }
          if (step != 1) {
            const std::uint16_t missed = static_cast<std::uint16_t>(step - 1U);
            imu_.gaps += missed;
            push({BusEventKind::kImuGap, kImuDevice, bus8, f.id, missed, 0, cycle_});
          }
        }
        imu_.accel = p.xyz;
        imu_.counter = p.counter;
        imu_.accel_fresh = true;
        imu_.seen = true;
      } else {
        imu_.gyro = p.xyz;
        imu_.gyro_fresh = true;
      }
      return;
    }
    case FrameRole::kEmcy: {
      co::Emcy e;
      if (co::decode_emcy(f, e) == co::EmcyStatus::kWrongLength) {
        push({BusEventKind::kPdoLength, k.device, bus8, f.id, f.len, 8, cycle_});
        return;
      }
      push({BusEventKind::kEmcy, k.device, bus8, f.id, e.code, e.error_register, cycle_});
      return;
    }
    case FrameRole::kHeartbeat:
      (void)heartbeats_.on_frame(rx);
      return;
    case FrameRole::kSync:
    case FrameRole::kNmt:
    case FrameRole::kDriveRpdo1:
    case FrameRole::kSdoRequest:
      // Only the master sends these: unless it is the echo of our own, another master is here.
      if (!rx.tx_echo)
        push({BusEventKind::kForeignFrame, k.device, bus8, f.id,
              f.len > 0 ? std::int64_t{f.data[0]} : -1, 0, cycle_});
      return;
    case FrameRole::kSdoResponse:
      return;  // configure-time traffic: nothing to do here
    case FrameRole::kUnknown:
    case FrameRole::kMasterHeartbeat:
    case FrameRole::kDeviceOther:
    case FrameRole::kForeignNode:
      if (master_node_ != 0 && f.id == co::heartbeat_id(master_node_) && !f.extended()) {
        if (!rx.tx_echo)  // someone else sends with our node id
          push({BusEventKind::kForeignFrame, kNoDevice, bus8, f.id,
                f.len > 0 ? std::int64_t{f.data[0]} : -1, 0, cycle_});
        return;
      }
      push({BusEventKind::kUnknownFrame, kNoDevice, bus8, f.id, f.len, 0, cycle_});
      return;
  }
}

void BusExchange::receive(std::int64_t now_ns) noexcept {
  n_events_ = 0;
  dropped_last_ = 0;
  for (std::size_t j = 0; j < n_joints_; ++j) joints_[j].fresh = false;
  imu_.accel_fresh = imu_.gyro_fresh = false;
  // Bounded: a flooding bus cannot hold the cycle; what is left waits for the next cycle.
  for (std::size_t batch = 0; batch < kMaxRxBatches; ++batch) {
    const std::size_t n = bus_.receive(rx_);
    for (std::size_t i = 0; i < n; ++i) {
      if (observer_ != nullptr) observer_(observer_ctx_, rx_[i]);
      const std::size_t b = rx_[i].iface < bus_of_iface_.size() ? bus_of_iface_[rx_[i].iface]
                                                                : kMaxBuses;
      if (b >= n_buses_) continue;  // an interface no configured bus uses
      on_frame(rx_[i], b);
    }
    rx_count_ += n;
    if (n < rx_.size()) break;
  }
  for (std::size_t j = 0; j < n_joints_; ++j)
    joints_[j].missing_cycles = joints_[j].fresh ? 0 : joints_[j].missing_cycles + 1;
  imu_.missing_cycles = imu_.accel_fresh ? 0 : imu_.missing_cycles + 1;

  // Heartbeats: compare every watched node with what we knew before this poll.
  const auto nodes = heartbeats_.nodes();
  std::array<bool, kMaxJoints + 1> was_lost{};
  std::array<std::uint32_t, kMaxJoints + 1> boots{};
  std::array<co::NmtState, kMaxJoints + 1> state{};
  for (std::size_t i = 0; i < nodes.size() && i < was_lost.size(); ++i) {
    was_lost[i] = nodes[i].lost;
    boots[i] = nodes[i].boot_ups;
    state[i] = nodes[i].state;
  }
  if (heartbeats_.poll(now_ns).any()) {
    for (std::size_t i = 0; i < nodes.size() && i < was_lost.size(); ++i) {
      const std::uint8_t dev = i < n_joints_ ? static_cast<std::uint8_t>(i) : kImuDevice;
      const std::size_t b = i < n_joints_ ? joint_bus_[i] : imu_bus_;
      const auto bus8 = static_cast<std::uint8_t>(b);
      const std::uint32_t id = co::heartbeat_id(nodes[i].node);
      if (nodes[i].lost && !was_lost[i])
        push({BusEventKind::kHeartbeatLost, dev, bus8, id, nodes[i].silent_ns / 1'000'000,
              nodes[i].timeout_ns / 1'000'000, cycle_});
      if (nodes[i].boot_ups != boots[i])
        push({BusEventKind::kBootUp, dev, bus8, id, 0, 0, cycle_});
      else if (nodes[i].state != state[i] && state[i] != co::NmtState::kUnknown &&
               nodes[i].state != co::NmtState::kOperational)
        push({BusEventKind::kNmtState, dev, bus8, id, static_cast<std::int64_t>(nodes[i].state),
              static_cast<std::int64_t>(co::NmtState::kOperational), cycle_});
    }
  }
}

bool BusExchange::heartbeats_heard_since(std::int64_t t_ns) const noexcept {
  const auto nodes = heartbeats_.nodes();
  for (std::size_t i = 0; i < nodes.size(); ++i) {
    const std::size_t b = i < n_joints_ ? joint_bus_[i] : imu_bus_;
    if (bus_lost(b) || nodes[i].lost) continue;
    if (nodes[i].last_ns < t_ns) return false;
  }
  return true;
}

void BusExchange::set_command(std::size_t j, std::uint16_t controlword,
                              std::int16_t torque) noexcept {
  if (j >= n_joints_) return;
  drivers::CanFrame& f = rpdo_[j];
  f.data[0] = static_cast<std::uint8_t>(controlword & 0xFF);
  f.data[1] = static_cast<std::uint8_t>(controlword >> 8);
  const auto t = static_cast<std::uint16_t>(torque);
  f.data[2] = static_cast<std::uint8_t>(t & 0xFF);
  f.data[3] = static_cast<std::uint8_t>(t >> 8);
}

drivers::BusStatus BusExchange::transmit() noexcept {
  // One batch per bus, in the order the cycle needs: the RPDOs (before the SYNC that applies
  // them), the SYNC, then the master heartbeat when it is due.
  std::array<std::size_t, kMaxBuses> count{};
  for (std::size_t j = 0; j < n_joints_; ++j) {
    const std::size_t b = joint_bus_[j];
    batch_[b][count[b]++] = rpdo_[j];
  }
  drivers::CanFrame sync;
  sync.id = co::kSyncId;
  const bool beat = heartbeat_every_ != 0 && cycle_ % heartbeat_every_ == 0;
  drivers::CanFrame hb;
  hb.id = co::heartbeat_id(master_node_);
  hb.len = 1;
  hb.data[0] = static_cast<std::uint8_t>(co::NmtState::kOperational);
  refused_last_ = 0;
  refusal_last_ = drivers::BusStatus::kOk;
  for (std::size_t b = 0; b < n_buses_; ++b) {
    if (lost_[b]) continue;  // set_bus_lost(): nothing more goes out there
    batch_[b][count[b]++] = sync;
    if (beat) batch_[b][count[b]++] = hb;
    const std::span<const drivers::CanFrame> frames(batch_[b].data(), count[b]);
    const drivers::SendResult r = bus_.send(iface_of_bus_[b], frames);
    tx_count_ += r.sent;
    if (beat && r.sent == count[b]) ++heartbeats_sent_;
    if (r.sent < count[b]) {
      push({BusEventKind::kTxRefused, kNoDevice, static_cast<std::uint8_t>(b),
            frames[r.sent].id, static_cast<std::int64_t>(r.status), 0, cycle_});
      if (refused_last_ == 0) {
        refusal_last_ = r.status;
        refused_bus_last_ = b;
      }
      refused_last_ += count[b] - r.sent;
    }
  }
  ++cycle_;
  return refusal_last_;
}

std::string describe(const BusEvent& e, const config::RobotConfig& cfg) {
  std::string who;
  const std::string bus = e.bus < cfg.buses.size() ? cfg.buses[e.bus].name : "?";
  if (e.device < cfg.joints.size()) {
    who = "joint " + cfg.joints[e.device].name + " (node " +
          std::to_string(cfg.joints[e.device].node) + " on " + bus + ")";
  } else if (e.device == kImuDevice && cfg.imu) {
    who = "IMU (node " + std::to_string(cfg.imu->node) + " on " + bus + ")";
  } else {
    who = "bus " + bus;
  }
  char id[16];
  std::snprintf(id, sizeof id, "0x%03X", e.id);
  std::string what;
  switch (e.kind) {
    case BusEventKind::kHeartbeatLost:
      what = "heartbeat lost: silent for " + std::to_string(e.value) + " ms (timeout " +
             std::to_string(e.expected) + " ms)";
      break;
    case BusEventKind::kBootUp: what = "boot-up message: the device has reset"; break;
    case BusEventKind::kNmtState:
      what = "reports NMT state " +
             std::string(co::to_string(static_cast<co::NmtState>(e.value))) +
             ", expected operational";
      break;
    case BusEventKind::kEmcy: {
      co::Emcy em;
      em.code = static_cast<std::uint16_t>(e.value);
      em.error_register = static_cast<std::uint8_t>(e.expected);
      em.node = e.device < cfg.joints.size() ? cfg.joints[e.device].node
                                             : (cfg.imu ? cfg.imu->node : 0);
      what = "EMCY: " + co::describe_emcy(em);
      break;
    }
    case BusEventKind::kPdoLength:
      what = std::string("frame ") + id + " has " + std::to_string(e.value) +
             " byte(s), expected " + std::to_string(e.expected);
      break;
    case BusEventKind::kUnknownFrame:
      what = std::string("frame ") + id + " (" + std::to_string(e.value) +
             " bytes) is from no configured device (unknown node id)";
      break;
    case BusEventKind::kImuGap:
      what = e.value == 0 ? std::string("the same sample counter again (a repeated sample)")
                          : "sample counter skipped " + std::to_string(e.value) + " sample(s)";
      break;
    case BusEventKind::kErrorFrame: {
      drivers::CanFrame f = drivers::make_error_frame(
          static_cast<std::uint32_t>(e.value), static_cast<std::uint8_t>((e.expected >> 16) & 0xFF),
          static_cast<std::uint8_t>((e.expected >> 8) & 0xFF),
          static_cast<std::uint8_t>(e.expected & 0xFF));
      what = "error frame: " + drivers::describe_error_frame(drivers::decode_error_frame(f));
      break;
    }
    case BusEventKind::kTxRefused:
      what = std::string("could not send ") + id + ": " +
             std::string(drivers::to_string(static_cast<drivers::BusStatus>(e.value)));
      break;
    case BusEventKind::kForeignFrame:
      what = std::string("frame ") + id + " that only the master sends, not sent by us: " +
             "another master is on the bus";
      break;
  }
  return "cycle " + std::to_string(e.cycle) + ": " + who + ": " + what;
}

}  // namespace ilcan::rt
