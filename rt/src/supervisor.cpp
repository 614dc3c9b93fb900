// The safety supervisor (supervisor.hpp).
#include "ilcan/rt/supervisor.hpp"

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
    case StopCause::kEnableTimeout: return StopCategory::kImmediate;
    case StopCause::kFollowingError:
    case StopCause::kVelocityLimit:
    case StopCause::kTorqueLimit:
    case StopCause::kErrorPassive:
    case StopCause::kOverruns:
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
    case StopCategory::kControlled: return "controlled halt (hold position, then quick stop)";
  }
  return "?";
}

std::string describe(const StopReason& r, const config::RobotConfig& cfg) {
  if (!r.stopped()) return "no stop";
  std::string who;
  if (r.joint != kNoJoint && r.joint < cfg.joints.size()) {
    const auto& j = cfg.joints[r.joint];
    who = " on joint " + std::to_string(r.joint + 1) + " (node " + std::to_string(j.node) +
          " on " + j.bus + ")";
  } else if (r.cause == StopCause::kBusOff || r.cause == StopCause::kErrorPassive ||
             r.cause == StopCause::kBusDown) {
    who = r.bus < cfg.buses.size() ? " on bus " + cfg.buses[r.bus].interface : "";
  } else if (r.cause == StopCause::kHeartbeatLost || r.cause == StopCause::kEmcy) {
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
      std::snprintf(buf, sizeof buf, ": error code 0x%04X, error register 0x%02X",
                    static_cast<unsigned>(r.value), static_cast<unsigned>(r.limit));
      break;
    case StopCause::kDriveLeftOperation:
      std::snprintf(buf, sizeof buf, ": statusword 0x%04X (%s)", static_cast<unsigned>(r.value),
                    std::string(drivers::canopen::to_string(drivers::canopen::decode_statusword(
                                    static_cast<std::uint16_t>(r.value))))
                        .c_str());
      break;
    case StopCause::kEnableTimeout:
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
  return "cycle " + std::to_string(r.cycle) + ": " + std::string(to_string(r.cause)) + who + buf +
         " — " + std::string(to_string(r.category()));
}

Supervisor::Supervisor(const config::RobotConfig& cfg, const SupervisorOptions& options)
    : options_(options), n_(cfg.joints.size()) {
  if (n_ > kMaxJoints)
    throw std::invalid_argument("supervisor: at most " + std::to_string(kMaxJoints) +
                                " joints, found " + std::to_string(n_));
  for (std::size_t j = 0; j < n_; ++j) {
    const auto& jc = cfg.joints[j];
    limits_[j] = {jc.limits.following_error_rad, jc.limits.velocity_rad_s, jc.limits.torque_Nm,
                  jc.gear_ratio};
  }
}

void Supervisor::trip(const StopReason& r) noexcept {
  if (reason_.stopped()) {
    ++later_;
    if (!escalation_.stopped() && reason_.category() == StopCategory::kControlled &&
        r.category() == StopCategory::kImmediate)
      escalation_ = r;
    return;
  }
  reason_ = r;
}

const StopReason& Supervisor::check_bus(std::uint64_t cycle, std::span<const BusEvent> events,
                                        const BusExchange& ex,
                                        std::span<const bool> enabled) noexcept {
  namespace co = drivers::canopen;
  for (const BusEvent& e : events) {
    const std::uint8_t joint = e.device < n_ ? e.device : kNoJoint;
    switch (e.kind) {
      case BusEventKind::kHeartbeatLost:
        trip({StopCause::kHeartbeatLost, joint, e.bus, static_cast<double>(e.value), 0, cycle});
        break;
      case BusEventKind::kEmcy:
        if (e.value != 0)  // 0x0000 = error reset / no error
          trip({StopCause::kEmcy, joint, e.bus, static_cast<double>(e.value),
                static_cast<double>(e.expected), cycle});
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
        if (static_cast<drivers::BusStatus>(e.value) == drivers::BusStatus::kDown)
          trip({StopCause::kBusDown, kNoJoint, e.bus, static_cast<double>(e.value), 0, cycle});
        break;  // ENOBUFS/EAGAIN are counted, not fatal (the next cycle sends again)
      default:
        break;
    }
  }
  for (std::size_t j = 0; j < n_ && j < enabled.size(); ++j) {
    const JointFeedback& f = ex.joint(j);
    if (f.missing_cycles > options_.feedback_timeout_cycles)
      trip({StopCause::kFeedbackMissing, static_cast<std::uint8_t>(j), 0,
            static_cast<double>(f.missing_cycles),
            static_cast<double>(options_.feedback_timeout_cycles), cycle});
    if (enabled[j] && f.fresh &&
        co::decode_statusword(f.statusword) != co::DriveState::kOperationEnabled)
      trip({StopCause::kDriveLeftOperation, static_cast<std::uint8_t>(j), 0,
            static_cast<double>(f.statusword), 0, cycle});
  }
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
    const double v_load = std::abs(c.velocity_rad_s / L.gear);
    if (L.velocity_rad_s > 0 && v_load > L.velocity_rad_s)
      trip({StopCause::kVelocityLimit, jj, 0, v_load, L.velocity_rad_s, cycle});
    const double tq = std::abs(c.torque_actual_Nm);
    if (L.torque_Nm > 0 && tq > L.torque_Nm * options_.torque_margin)
      trip({StopCause::kTorqueLimit, jj, 0, tq, L.torque_Nm, cycle});
  }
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
