// The safety supervisor (supervisor.hpp).
#include "ilcan/rt/supervisor.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <stdexcept>

#include "ilcan/drivers/canopen.hpp"
#include "ilcan/drivers/error_frame.hpp"

namespace ilcan::rt {

StopCategory category_of(StopCause c) noexcept {
  switch (c) {
    case StopCause::kNone: return StopCategory::kNone;
    case StopCause::kFeedbackMissing:
    case StopCause::kHeartbeatLost:
    case StopCause::kEmcy:
    case StopCause::kDriveLeftOperation:
    case StopCause::kBusOff:
    case StopCause::kBusDown:
    case StopCause::kNonFinite:
    case StopCause::kEnableTimeout:
    case StopCause::kDeviceReset:
    case StopCause::kNmtStateLost:
    case StopCause::kForeignFrame:
    case StopCause::kEventOverflow:
    case StopCause::kTxRefused:
    case StopCause::kStatusBits:
    case StopCause::kStartPosition:
    case StopCause::kClockError:
    case StopCause::kLateCycle:
    case StopCause::kOperatorImmediate:
    case StopCause::kDisableTimeout: return StopCategory::kImmediate;
    case StopCause::kEndState: return StopCategory::kImmediate;
    case StopCause::kFollowingError:
    case StopCause::kVelocityLimit:
    case StopCause::kTorqueLimit:
    case StopCause::kErrorPassive:
    case StopCause::kOverruns:
    case StopCause::kOverrunRate:
    case StopCause::kPositionLimit:
    case StopCause::kSaturation:
    case StopCause::kEmcyWarning:
    case StopCause::kImuLost:
    case StopCause::kOperator: return StopCategory::kControlled;
  }
  return StopCategory::kImmediate;
}

std::string_view to_string(StopCause c) noexcept {
  switch (c) {
    case StopCause::kNone: return "none";
    case StopCause::kFeedbackMissing: return "feedback missing";
    case StopCause::kHeartbeatLost: return "heartbeat lost";
    case StopCause::kEmcy: return "EMCY";
    case StopCause::kDriveLeftOperation: return "drive left operation enabled";
    case StopCause::kBusOff: return "bus-off";
    case StopCause::kBusDown: return "bus refuses frames";
    case StopCause::kNonFinite: return "non-finite value in the control law";
    case StopCause::kEnableTimeout: return "drive not enabled in time";
    case StopCause::kDeviceReset: return "device reset (boot-up message)";
    case StopCause::kNmtStateLost: return "device left NMT operational";
    case StopCause::kForeignFrame: return "another master on the bus";
    case StopCause::kEventOverflow: return "bus event list overflow";
    case StopCause::kTxRefused: return "bus refuses frames";
    case StopCause::kStatusBits: return "drive statusword lost a required bit";
    case StopCause::kStartPosition: return "joint too far from the table's start to enable";
    case StopCause::kClockError: return "cyclic clock failed";
    case StopCause::kLateCycle: return "cycle far too late";
    case StopCause::kOperatorImmediate: return "operator stop, second signal";
    case StopCause::kDisableTimeout: return "drive did not disable operation in time";
    case StopCause::kEndState: return "drive not disabled at the end";
    case StopCause::kOverrunRate: return "overrun rate";
    case StopCause::kPositionLimit: return "position beyond limit";
    case StopCause::kSaturation: return "torque command saturated";
    case StopCause::kEmcyWarning: return "EMCY (drive still enabled)";
    case StopCause::kImuLost: return "IMU lost";
    case StopCause::kFollowingError: return "following error";
    case StopCause::kVelocityLimit: return "velocity beyond limit";
    case StopCause::kTorqueLimit: return "torque beyond limit";
    case StopCause::kErrorPassive: return "error-passive";
    case StopCause::kOverruns: return "consecutive overruns";
    case StopCause::kOperator: return "operator stop";
  }
  return "?";
}

std::string_view to_string(StopCategory c) noexcept {
  switch (c) {
    case StopCategory::kNone: return "none";
    case StopCategory::kImmediate: return "immediate stop (zero torque, quick stop)";
    case StopCategory::kControlled: return "controlled halt (hold position, then disable operation)";
  }
  return "?";
}

namespace {
//! Bus b by its configured name, and the interface it runs on when that differs (ilcan-rt's
//! --bus maps the buses onto other interfaces): "can1", "can1 (vcan1)".
std::string bus_label(const config::RobotConfig& cfg, std::size_t b) {
  if (b >= cfg.buses.size()) return "?";
  const auto& bus = cfg.buses[b];
  return bus.interface.empty() || bus.interface == bus.name ? bus.name
                                                            : bus.name + " (" + bus.interface + ")";
}
}  // namespace

std::string describe(const StopReason& r, const config::RobotConfig& cfg) {
  if (!r.stopped()) return "no stop";
  std::string who;
  if (r.joint != kNoJoint && r.joint < cfg.joints.size()) {
    const auto& j = cfg.joints[r.joint];
    who = " on joint " + std::to_string(r.joint + 1) + " (node " + std::to_string(j.node) +
          " on " + j.bus + ")";
  } else if (r.cause == StopCause::kBusOff || r.cause == StopCause::kErrorPassive ||
             r.cause == StopCause::kBusDown || r.cause == StopCause::kTxRefused ||
             r.cause == StopCause::kForeignFrame) {
    who = r.bus < cfg.buses.size() ? " on bus " + bus_label(cfg, r.bus) : "";
  } else if (r.cause == StopCause::kHeartbeatLost || r.cause == StopCause::kEmcy ||
             r.cause == StopCause::kDeviceReset || r.cause == StopCause::kNmtStateLost) {
    who = " of the IMU";
  }
  char buf[160];
  switch (r.cause) {
    case StopCause::kFeedbackMissing:
      std::snprintf(buf, sizeof buf, ": no TPDO for %.0f cycles (limit %.0f)", r.value, r.limit);
      break;
    case StopCause::kHeartbeatLost:
      std::snprintf(buf, sizeof buf, ": silent for %.0f ms", r.value);
      break;
    case StopCause::kEmcy:
    case StopCause::kEmcyWarning:
      std::snprintf(buf, sizeof buf, ": error code 0x%04X, error register 0x%02X",
                    static_cast<unsigned>(r.value), static_cast<unsigned>(r.limit));
      break;
    case StopCause::kDriveLeftOperation:
    case StopCause::kEndState:
      std::snprintf(buf, sizeof buf, ": statusword 0x%04X (%s)", static_cast<unsigned>(r.value),
                    std::string(drivers::canopen::to_string(drivers::canopen::decode_statusword(
                                    static_cast<std::uint16_t>(r.value))))
                        .c_str());
      break;
    case StopCause::kEnableTimeout:
    case StopCause::kDisableTimeout:
      std::snprintf(buf, sizeof buf, ": statusword 0x%04X after %.0f cycles",
                    static_cast<unsigned>(r.value), r.limit);
      break;
    case StopCause::kBusOff:
    case StopCause::kErrorPassive:
      std::snprintf(buf, sizeof buf, ": error classes 0x%03X", static_cast<unsigned>(r.value));
      break;
    case StopCause::kBusDown:
      std::snprintf(buf, sizeof buf, ": %s",
                    std::string(drivers::to_string(static_cast<drivers::BusStatus>(r.value)))
                        .c_str());
      break;
    case StopCause::kFollowingError:
      std::snprintf(buf, sizeof buf, ": %.4g rad > %.4g rad (motor side)", r.value, r.limit);
      break;
    case StopCause::kVelocityLimit:
      std::snprintf(buf, sizeof buf, ": %.4g rad/s > %.4g rad/s (load side)", r.value, r.limit);
      break;
    case StopCause::kTorqueLimit:
      std::snprintf(buf, sizeof buf, ": %.4g Nm > %.4g Nm", r.value, r.limit);
      break;
    case StopCause::kOverruns:
      std::snprintf(buf, sizeof buf, ": %.0f in a row (limit %.0f)", r.value, r.limit);
      break;
    case StopCause::kDeviceReset:
      std::snprintf(buf, sizeof buf, ": it lost its configuration; reboot with ilcan-rt");
      break;
    case StopCause::kNmtStateLost:
      std::snprintf(buf, sizeof buf, ": reports %s",
                    std::string(drivers::canopen::to_string(
                                    static_cast<drivers::canopen::NmtState>(r.value)))
                        .c_str());
      break;
    case StopCause::kForeignFrame:
      std::snprintf(buf, sizeof buf, ": frame 0x%03X not sent by ilcan-rt",
                    static_cast<unsigned>(r.value));
      break;
    case StopCause::kEventOverflow:
      std::snprintf(buf, sizeof buf, ": %.0f event(s) beyond the %.0f a cycle keeps", r.value,
                    r.limit);
      break;
    case StopCause::kTxRefused:
      std::snprintf(buf, sizeof buf, ": %.0f cycles in a row (limit %.0f)", r.value, r.limit);
      break;
    case StopCause::kStatusBits:
      std::snprintf(buf, sizeof buf, ": statusword 0x%04X without bit 0x%04X (%s)",
                    static_cast<unsigned>(r.value), static_cast<unsigned>(r.limit),
                    static_cast<unsigned>(r.limit) == drivers::canopen::kSwRemote
                        ? "remote: the drive no longer obeys the bus"
                        : "drive follows the command value");
      break;
    case StopCause::kStartPosition:
      std::snprintf(buf, sizeof buf,
                    ": motor position %.4g rad from the table's first reference, tolerance "
                    "%.4g rad (start the robot at the table's first posture)",
                    r.value, r.limit);
      break;
    case StopCause::kLateCycle:
      std::snprintf(buf, sizeof buf, ": %.1f periods late (limit %.0f)", r.value, r.limit);
      break;
    case StopCause::kOverrunRate:
      std::snprintf(buf, sizeof buf, ": %.0f per mille of the window (limit %.0f)", r.value,
                    r.limit);
      break;
    case StopCause::kPositionLimit:
      std::snprintf(buf, sizeof buf, ": %.4g rad beyond %.4g rad (load side)", r.value, r.limit);
      break;
    case StopCause::kSaturation:
      std::snprintf(buf, sizeof buf, ": %.0f cycles in a row at the limit (allowed %.0f)",
                    r.value, r.limit);
      break;
    case StopCause::kImuLost:
      if (r.limit > 0) {
        std::snprintf(buf, sizeof buf, ": no new sample for %.0f cycles (limit %.0f)", r.value,
                      r.limit);
      } else if (r.limit < 0) {
        std::snprintf(buf, sizeof buf, ": EMCY 0x%04X", static_cast<unsigned>(r.value));
      } else {
        std::snprintf(buf, sizeof buf, ": heartbeat silent for %.0f ms", r.value);
      }
      break;
    case StopCause::kOperatorImmediate:
    case StopCause::kOperator:
      if (r.value > 0) {
        std::snprintf(buf, sizeof buf, ": signal %.0f", r.value);
      } else {
        buf[0] = '\0';
      }
      break;
    default:
      buf[0] = '\0';
  }
  std::string text = "cycle " + std::to_string(r.cycle) + ": " + std::string(to_string(r.cause)) +
                     who + buf + " — " + std::string(to_string(r.category()));
  // A bus-off or vanished bus carries nothing more (Controller: the bus is lost): say which
  // devices the stop cannot reach and how they stop without it.
  const bool lost = r.cause == StopCause::kBusOff ||
                    (r.cause == StopCause::kBusDown &&
                     static_cast<drivers::BusStatus>(r.value) == drivers::BusStatus::kDown);
  if (lost && r.bus < cfg.buses.size()) {
    const std::string& bus = cfg.buses[r.bus].name;
    std::string devices;
    for (const auto& j : cfg.joints)
      if (j.bus == bus)
        devices += (devices.empty() ? "" : ", ") + j.name + " (node " + std::to_string(j.node) + ")";
    if (cfg.imu && cfg.imu->bus == bus)
      devices += (devices.empty() ? "" : ", ") + std::string("IMU (node ") +
                 std::to_string(cfg.imu->node) + ")";
    static constexpr std::array<const char*, 4> kReaction{"no action", "fault", "disable voltage",
                                                           "quick stop"};
    const auto a = static_cast<std::size_t>(cfg.master.abort_connection);
    text += " on the other buses; unreachable on " + bus_label(cfg, r.bus) + ": " +
            (devices.empty() ? std::string("no configured device") : devices) +
            " — nothing more is sent there; each stops itself when the master heartbeat stops "
            "(0x1016 consumer time " +
            std::to_string(cfg.master.consumer_ms) + " ms, then 0x6007 = " +
            std::to_string(cfg.master.abort_connection) + ": " +
            (a < kReaction.size() ? kReaction[a] : "?") + ")";
  }
  return text;
}

Supervisor::Supervisor(const config::RobotConfig& cfg, const SupervisorOptions& options)
    : options_(options), n_(cfg.joints.size()) {
  if (n_ > kMaxJoints)
    throw std::invalid_argument("supervisor: at most " + std::to_string(kMaxJoints) +
                                " joints, found " + std::to_string(n_));
  for (std::size_t j = 0; j < n_; ++j) {
    const auto& jc = cfg.joints[j];
    limits_[j] = {jc.limits.following_error_rad, jc.limits.velocity_rad_s, jc.limits.torque_Nm,
                  jc.gear_ratio, jc.limits.position_min_rad, jc.limits.position_max_rad};
  }
  if (options_.overrun_window == 0 || options_.overrun_window > 64 * window_.size())
    throw std::invalid_argument("supervisor: overrun window must be 1.." +
                                std::to_string(64 * window_.size()) + " cycles, found " +
                                std::to_string(options_.overrun_window));
  has_imu_ = cfg.imu.has_value();
}

void Supervisor::trip(const StopReason& r) noexcept {
  if (reason_.stopped()) {
    // A condition that stays true through the halt by its nature (the IMU still silent, the
    // overrun window still above its rate, the held position still beyond its limit) is the
    // latched finding again, not a new one. A following error, velocity, torque or saturation
    // found again means the halt does not hold the robot: that still escalates.
    const bool persists = r.cause == StopCause::kImuLost || r.cause == StopCause::kOverrunRate ||
                          r.cause == StopCause::kPositionLimit;
    if (persists && r.cause == reason_.cause && r.joint == reason_.joint) return;
    ++later_;
    if (!escalation_.stopped() && reason_.category() == StopCategory::kControlled &&
        (r.category() == StopCategory::kImmediate || halting_))
      escalation_ = r;
    return;
  }
  reason_ = r;
}

const StopReason& Supervisor::check_bus(std::uint64_t cycle, std::span<const BusEvent> events,
                                        const BusExchange& ex,
                                        std::span<const bool> enabled) noexcept {
  namespace co = drivers::canopen;
  const auto still_enabled = [&](std::uint8_t j) {
    return j < n_ && j < enabled.size() && enabled[j] &&
           co::decode_statusword(ex.joint(j).statusword) == co::DriveState::kOperationEnabled;
  };
  for (const BusEvent& e : events) {
    const std::uint8_t joint = e.device < n_ ? e.device : kNoJoint;
    const bool imu = e.device == kImuDevice;
    switch (e.kind) {
      case BusEventKind::kHeartbeatLost:
        if (imu) {
          trip({StopCause::kImuLost, kNoJoint, e.bus, static_cast<double>(e.value), 0, cycle});
        } else {
          trip({StopCause::kHeartbeatLost, joint, e.bus, static_cast<double>(e.value), 0, cycle});
        }
        break;
      case BusEventKind::kBootUp:
        trip({StopCause::kDeviceReset, joint, e.bus, 0, 0, cycle});
        break;
      case BusEventKind::kNmtState:
        trip({StopCause::kNmtStateLost, joint, e.bus, static_cast<double>(e.value),
              static_cast<double>(e.expected), cycle});
        break;
      case BusEventKind::kEmcy:
        if (e.value == 0) break;  // 0x0000 = error reset / no error
        if (imu) {
          trip({StopCause::kImuLost, kNoJoint, e.bus, static_cast<double>(e.value), -1, cycle});
        } else if (still_enabled(joint)) {
          // A warning: the drive still follows. If it faults, its statusword trips below (now
          // or at its next TPDO) and escalates the halt.
          trip({StopCause::kEmcyWarning, joint, e.bus, static_cast<double>(e.value),
                static_cast<double>(e.expected), cycle});
        } else {
          trip({StopCause::kEmcy, joint, e.bus, static_cast<double>(e.value),
                static_cast<double>(e.expected), cycle});
        }
        break;
      case BusEventKind::kErrorFrame: {
        const auto classes = static_cast<std::uint32_t>(e.value);
        const auto ctrl = static_cast<std::uint8_t>((e.expected >> 16) & 0xFF);
        if (classes & drivers::kErrBusOff) {
          trip({StopCause::kBusOff, kNoJoint, e.bus, static_cast<double>(classes), 0, cycle});
        } else if ((classes & drivers::kErrCrtl) &&
                   (ctrl & (drivers::kCtrlRxPassive | drivers::kCtrlTxPassive))) {
          trip({StopCause::kErrorPassive, kNoJoint, e.bus, static_cast<double>(classes),
                static_cast<double>(e.expected & 0xFFFF), cycle});
        }
        break;
      }
      case BusEventKind::kTxRefused:
        break;  // check_transmit() sees refusals in the cycle they happen
      case BusEventKind::kForeignFrame:
        trip({StopCause::kForeignFrame, kNoJoint, e.bus, static_cast<double>(e.id), 0, cycle});
        break;
      case BusEventKind::kPdoLength:
      case BusEventKind::kUnknownFrame:
      case BusEventKind::kImuGap:
        break;  // counted in the trace; a short PDO also leaves the feedback missing
    }
  }
  // Before a device's first TPDO (after the NMT start of cycle 0), the longer first wait.
  const std::uint32_t first_allowed =
      std::max(options_.first_feedback_cycles, options_.feedback_timeout_cycles);
  for (std::size_t j = 0; j < n_ && j < enabled.size(); ++j) {
    const JointFeedback& f = ex.joint(j);
    const auto jj = static_cast<std::uint8_t>(j);
    heard_[j] = heard_[j] || f.fresh;
    const std::uint32_t allowed = heard_[j] ? options_.feedback_timeout_cycles : first_allowed;
    if (f.missing_cycles > allowed)
      trip({StopCause::kFeedbackMissing, jj, 0, static_cast<double>(f.missing_cycles),
            static_cast<double>(allowed), cycle});
    if (!enabled[j] || !f.fresh) continue;
    if (co::decode_statusword(f.statusword) != co::DriveState::kOperationEnabled) {
      trip({StopCause::kDriveLeftOperation, jj, 0, static_cast<double>(f.statusword), 0, cycle});
    } else if ((f.statusword & co::kSwRemote) == 0) {
      trip({StopCause::kStatusBits, jj, 0, static_cast<double>(f.statusword),
            static_cast<double>(co::kSwRemote), cycle});
    } else if ((f.statusword & co::kSwDriveFollows) == 0) {
      trip({StopCause::kStatusBits, jj, 0, static_cast<double>(f.statusword),
            static_cast<double>(co::kSwDriveFollows), cycle});
    }
  }
  imu_heard_ = imu_heard_ || ex.imu().accel_fresh;
  const std::uint32_t imu_allowed = imu_heard_ ? options_.feedback_timeout_cycles : first_allowed;
  if (has_imu_ && ex.imu().missing_cycles > imu_allowed)
    trip({StopCause::kImuLost, kNoJoint, 0, static_cast<double>(ex.imu().missing_cycles),
          static_cast<double>(imu_allowed), cycle});
  return reason_;
}

const StopReason& Supervisor::check_control(std::uint64_t cycle,
                                            std::span<const JointCheck> joints) noexcept {
  for (std::size_t j = 0; j < n_ && j < joints.size(); ++j) {
    const JointCheck& c = joints[j];
    const Limits& L = limits_[j];
    const auto jj = static_cast<std::uint8_t>(j);
    if (!std::isfinite(c.reference_rad) || !std::isfinite(c.position_rad) ||
        !std::isfinite(c.velocity_rad_s)) {
      trip({StopCause::kNonFinite, jj, 0, 0, 0, cycle});
      continue;
    }
    const double follow = std::abs(c.reference_rad - c.position_rad);
    if (L.following_rad > 0 && follow > L.following_rad)
      trip({StopCause::kFollowingError, jj, 0, follow, L.following_rad, cycle});
    const auto check_position = [&] {
      if (L.position_max_rad <= L.position_min_rad) return;  // no range configured
      const double q_l = c.position_rad / L.gear;
      if (q_l > L.position_max_rad)
        trip({StopCause::kPositionLimit, jj, 0, q_l, L.position_max_rad, cycle});
      if (q_l < L.position_min_rad)
        trip({StopCause::kPositionLimit, jj, 0, q_l, L.position_min_rad, cycle});
    };
    // While a controlled halt runs, the robot decelerates from where the stop found it: its
    // speed, torque and saturation are the stop at work; holding is judged by the following
    // error against the hold reference and the position range (any of them escalates).
    if (halting_) {
      check_position();
      continue;
    }
    const double v_load = std::abs(c.velocity_rad_s / L.gear);
    if (L.velocity_rad_s > 0 && v_load > L.velocity_rad_s)
      trip({StopCause::kVelocityLimit, jj, 0, v_load, L.velocity_rad_s, cycle});
    const double tq = std::abs(c.torque_actual_Nm);
    if (L.torque_Nm > 0 && tq > L.torque_Nm * options_.torque_margin)
      trip({StopCause::kTorqueLimit, jj, 0, tq, L.torque_Nm, cycle});
    check_position();
    saturated_[j] = c.saturated ? saturated_[j] + 1 : 0;
    if (options_.max_saturated_cycles > 0 && saturated_[j] > options_.max_saturated_cycles)
      trip({StopCause::kSaturation, jj, 0, static_cast<double>(saturated_[j]),
            static_cast<double>(options_.max_saturated_cycles), cycle});
  }
  return reason_;
}

const StopReason& Supervisor::check_timing(std::uint64_t cycle, bool overrun,
                                           std::uint64_t consecutive, double late_periods,
                                           bool clock_error) noexcept {
  if (clock_error) trip({StopCause::kClockError, kNoJoint, 0, 0, 0, cycle});
  if (options_.max_late_periods > 0 && late_periods > options_.max_late_periods)
    trip({StopCause::kLateCycle, kNoJoint, 0, late_periods,
          static_cast<double>(options_.max_late_periods), cycle});
  // The window: one bit per cycle; the oldest leaves when a new one enters.
  const std::uint32_t w = options_.overrun_window;
  const std::uint32_t word = window_pos_ / 64, bit = window_pos_ % 64;
  const bool old = (window_[word] >> bit) & 1U;
  if (window_filled_ >= w && old) --window_count_;
  window_[word] = (window_[word] & ~(std::uint64_t{1} << bit)) |
                  (static_cast<std::uint64_t>(overrun) << bit);
  if (overrun) ++window_count_;
  window_pos_ = window_pos_ + 1 == w ? 0 : window_pos_ + 1;
  if (window_filled_ < w) ++window_filled_;
  if (options_.max_overrun_permille > 0 &&
      std::uint64_t{window_count_} * 1000 > std::uint64_t{options_.max_overrun_permille} * w)
    trip({StopCause::kOverrunRate, kNoJoint, 0, 1000.0 * window_count_ / w,
          static_cast<double>(options_.max_overrun_permille), cycle});
  return check_overruns(cycle, consecutive);
}

const StopReason& Supervisor::check_transmit(std::uint64_t cycle, std::size_t refused,
                                             drivers::BusStatus status,
                                             std::size_t bus) noexcept {
  if (refused == 0) {
    refused_cycles_ = 0;
    return reason_;
  }
  ++refused_cycles_;
  const auto bus8 = static_cast<std::uint8_t>(bus);
  if (status == drivers::BusStatus::kDown || status == drivers::BusStatus::kInvalid ||
      status == drivers::BusStatus::kError)
    trip({StopCause::kBusDown, kNoJoint, bus8, static_cast<double>(status), 0, cycle});
  if (refused_cycles_ >= options_.max_refused_cycles)
    trip({StopCause::kTxRefused, kNoJoint, bus8, static_cast<double>(refused_cycles_),
          static_cast<double>(options_.max_refused_cycles), cycle});
  return reason_;
}

const StopReason& Supervisor::check_events_dropped(std::uint64_t cycle,
                                                   std::uint64_t dropped) noexcept {
  if (dropped > 0)
    trip({StopCause::kEventOverflow, kNoJoint, 0, static_cast<double>(dropped),
          static_cast<double>(kMaxEvents), cycle});
  return reason_;
}

const StopReason& Supervisor::check_overruns(std::uint64_t cycle,
                                             std::uint64_t consecutive) noexcept {
  if (options_.max_consecutive_overruns > 0 && consecutive >= options_.max_consecutive_overruns)
    trip({StopCause::kOverruns, kNoJoint, 0, static_cast<double>(consecutive),
          static_cast<double>(options_.max_consecutive_overruns), cycle});
  return reason_;
}

}  // namespace ilcan::rt
