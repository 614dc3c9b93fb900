#include "ilcan/sim/drive_emulator.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>

#include "ilcan/drivers/canopen.hpp"
#include "ilcan/sim/emcy.hpp"

namespace ilcan::sim {
namespace co = ilcan::drivers::canopen;

namespace {

constexpr std::uint32_t kDeviceTypeServo = 0x00020192;    //!< CiA 402, servo drive
constexpr std::uint32_t kSupportedModesCst = 0x00000200;  //!< 0x6502 bit 9: CST
constexpr double kTwoPi = 2.0 * std::numbers::pi;
// CiA 402 objects not (yet) in drivers' canopen.hpp.
constexpr std::uint16_t kAbortConnectionOption = 0x6007;  //!< I16 0..3
constexpr std::uint16_t kQuickStopDeceleration = 0x6085;  //!< U32 [counts/s^2]
constexpr std::uint16_t kTorqueSlope = 0x6087;            //!< U32 [0.1 % of rated per s]
constexpr std::uint16_t kUserLabel = 0x2000;              //!< VISIBLE_STRING rw
constexpr std::size_t kUserLabelBytes = 32;               //!< its capacity [bytes]
//! Objects a drive may lack (DriveConfig::absent_objects).
constexpr std::uint16_t kOptionalObjects[] = {kAbortConnectionOption, co::kErrorCode,
                                              co::kFollowingErrorWindow, kQuickStopDeceleration,
                                              kTorqueSlope, 0x608F, 0x6091, co::kInterpolationPeriod,
                                              0x6502};

DeviceConfig make_device_config(const DriveConfig& c) {
  DeviceConfig d;
  d.node_id = c.node_id;
  d.iface = c.iface;
  d.device_type = kDeviceTypeServo;
  d.device_name = c.device_name;
  d.identity = c.identity;
  d.heartbeat_ms = c.heartbeat_ms;
  d.consumer_heartbeats = c.consumer_heartbeats;
  d.sdo_timeout_ns = c.sdo_timeout_ns;
  d.max_mapped_objects = c.max_mapped_objects;
  if (c.default_pdo_mapping) {
    using std::begin, std::end;
    d.rpdo[0] = PdoDefault{true, 0, 1, 0, {begin(drive_pdo::kRpdo1), end(drive_pdo::kRpdo1)}};
    d.tpdo[0] = PdoDefault{true, 0, 1, 0, {begin(drive_pdo::kTpdo1), end(drive_pdo::kTpdo1)}};
    d.tpdo[1] = PdoDefault{false, 0, 1, 0, {begin(drive_pdo::kTpdo2), end(drive_pdo::kTpdo2)}};
  }
  return d;
}

[[noreturn]] void bad(const DriveConfig& c, const std::string& what) {
  throw std::invalid_argument("DriveConfig (node " + std::to_string(c.node_id) + "): " + what);
}

//! Rounds to the nearest integer and saturates to [lo, hi].
std::int64_t round_clamp(double v, std::int64_t lo, std::int64_t hi) noexcept {
  if (!std::isfinite(v)) return 0;
  if (v <= static_cast<double>(lo)) return lo;
  if (v >= static_cast<double>(hi)) return hi;
  return std::llround(v);
}

}  // namespace

std::pair<std::uint32_t, std::uint32_t> gear_ratio_revolutions(double gear_ratio) {
  for (std::uint32_t shaft = 1;; ++shaft) {
    const double motor = std::round(gear_ratio * shaft);
    if (std::abs(motor / shaft - gear_ratio) <= 1e-9 * gear_ratio || shaft == 1000)
      return {static_cast<std::uint32_t>(std::max(1.0, motor)), shaft};
  }
}

DriveEmulator::DriveEmulator(drivers::CanBus& bus, const DriveConfig& config, MotorModel* motor)
    : config_(config),
      own_motor_(motor == nullptr ? std::make_unique<FirstOrderMotor>(config.motor) : nullptr),
      motor_(motor == nullptr ? own_motor_.get() : motor),
      device_(bus, make_device_config(config), *this) {
  const DriveConfig& c = config_;
  if (c.counts_per_rev == 0) bad(c, "expected counts_per_rev > 0, found 0");
  if (c.rated_torque_mNm == 0) bad(c, "expected rated_torque_mNm > 0, found 0");
  if (c.quick_stop_option < 0 || c.quick_stop_option > 8)
    bad(c, "expected quick_stop_option 0..8, found " + std::to_string(c.quick_stop_option));
  if (c.abort_connection_option < 0 || c.abort_connection_option > 3) {
    bad(c, "expected abort_connection_option 0..3, found " +
               std::to_string(c.abort_connection_option));
  }
  if (c.consumer_heartbeats < 1 || c.consumer_heartbeats > 8) {
    bad(c, "expected consumer_heartbeats 1..8 (0x1016 entries), found " +
               std::to_string(c.consumer_heartbeats));
  }
  if (c.initial_mode != 0 && c.initial_mode != co::kModeCyclicSyncTorque)
    bad(c, "expected initial_mode 0 or 10, found " + std::to_string(c.initial_mode));
  if (c.self_test_ns < 0 || c.fault_reaction_ns < 0)
    bad(c, "expected self_test_ns and fault_reaction_ns >= 0");
  if (!std::isfinite(c.standstill_rad_s) || c.standstill_rad_s <= 0.0)
    bad(c, "expected standstill_rad_s > 0, found " + std::to_string(c.standstill_rad_s));
  if (c.mode_change_ns < 0) bad(c, "expected mode_change_ns >= 0, found " +
                                       std::to_string(c.mode_change_ns));
  for (const std::uint16_t a : c.absent_objects) {
    if (std::find(std::begin(kOptionalObjects), std::end(kOptionalObjects), a) ==
        std::end(kOptionalObjects)) {
      bad(c, "absent_objects: expected one of 0x6007 0x603F 0x6065 0x6085 0x6087 0x608F 0x6091 "
             "0x60C2 0x6502 (objects a drive may lack), found " + object_name(a, 0).substr(0, 6));
    }
  }

  using A = Access;
  using T = DataType;
  ObjectDictionary& dict = device_.od();
  // Adds spec unless the configuration says the drive lacks its object (a vendor quirk).
  struct Adder {
    ObjectDictionary& od;
    const std::vector<std::uint16_t>& absent;
    ObjectId add(const ObjectSpec& spec) const {
      if (std::find(absent.begin(), absent.end(), spec.index) != absent.end()) return kNoObject;
      return od.add(spec);
    }
  } od{dict, c.absent_objects};
  error_code_ =
      od.add(ObjectSpec(co::kErrorCode, 0, T::kUnsigned16, A::kReadOnly, "error code").map());
  abort_option_ = od.add(ObjectSpec(kAbortConnectionOption, 0, T::kInteger16, A::kReadWrite,
                                    "abort connection option code")
                             .range(0, 3)
                             .init(c.abort_connection_option));
  controlword_ =
      od.add(ObjectSpec(co::kControlword, 0, T::kUnsigned16, A::kReadWrite, "controlword").map());
  statusword_ =
      od.add(ObjectSpec(co::kStatusword, 0, T::kUnsigned16, A::kReadOnly, "statusword").map());
  quick_stop_option_ = od.add(
      ObjectSpec(co::kQuickStopOption, 0, T::kInteger16, A::kReadWrite, "quick stop option code")
          .range(0, 8)
          .init(c.quick_stop_option));
  od.add(ObjectSpec(kQuickStopDeceleration, 0, T::kUnsigned32, A::kReadWrite,
                    "quick stop deceleration [counts/s^2]")
             .init(c.quick_stop_deceleration));
  torque_slope_ = od.add(
      ObjectSpec(kTorqueSlope, 0, T::kUnsigned32, A::kReadWrite, "torque slope [0.1 % rated/s]")
          .init(c.torque_slope));
  mode_ =
      od.add(ObjectSpec(co::kModesOfOperation, 0, T::kInteger8, A::kReadWrite, "modes of operation")
                 .map()
                 .init(c.initial_mode));
  mode_display_ = od.add(ObjectSpec(co::kModesOfOperationDisplay, 0, T::kInteger8, A::kReadOnly,
                                    "modes of operation display")
                             .map()
                             .init(c.initial_mode));
  position_ = od.add(
      ObjectSpec(co::kPositionActual, 0, T::kInteger32, A::kReadOnly, "position actual [counts]")
          .map());
  od.add(ObjectSpec(co::kFollowingErrorWindow, 0, T::kUnsigned32, A::kReadWrite,
                    "following error window [counts]")
             .init(c.following_error_window));
  velocity_ = od.add(
      ObjectSpec(co::kVelocityActual, 0, T::kInteger32, A::kReadOnly, "velocity actual [counts/s]")
          .map());
  target_torque_ = od.add(
      ObjectSpec(co::kTargetTorque, 0, T::kInteger16, A::kReadWrite, "target torque [0.1 % rated]")
          .map());
  max_torque_ = od.add(
      ObjectSpec(co::kMaxTorque, 0, T::kUnsigned16, A::kReadWrite, "max torque [0.1 % rated]")
          .map()
          .init(c.max_torque));
  rated_torque_ = od.add(
      ObjectSpec(co::kRatedTorque, 0, T::kUnsigned32, A::kReadOnly, "motor rated torque [mNm]")
          .init(c.rated_torque_mNm));
  torque_actual_ = od.add(
      ObjectSpec(co::kTorqueActual, 0, T::kInteger16, A::kReadOnly, "torque actual [0.1 % rated]")
          .map());
  od.add(ObjectSpec(0x608F, 0, T::kUnsigned8, A::kConst, "position encoder resolution entries")
             .init(2));
  od.add(ObjectSpec(0x608F, 1, T::kUnsigned32, A::kReadOnly, "encoder increments [counts]")
             .init(c.counts_per_rev));
  od.add(ObjectSpec(0x608F, 2, T::kUnsigned32, A::kReadOnly, "motor revolutions").init(1));
  if (c.gear_motor_revs == 0 || c.gear_shaft_revs == 0)
    bad(c, "expected gear_motor_revs and gear_shaft_revs > 0 (0x6091)");
  od.add(ObjectSpec(0x6091, 0, T::kUnsigned8, A::kConst, "gear ratio entries").init(2));
  od.add(ObjectSpec(0x6091, 1, T::kUnsigned32, A::kReadOnly, "motor revolutions")
             .init(c.gear_motor_revs));
  od.add(ObjectSpec(0x6091, 2, T::kUnsigned32, A::kReadOnly, "shaft revolutions")
             .init(c.gear_shaft_revs));
  // Interpolation period (the master's boot may write it; CST does not interpolate): 1·10^-3 s.
  od.add(ObjectSpec(co::kInterpolationPeriod, 0, T::kUnsigned8, A::kConst,
                    "interpolation period entries")
             .init(2));
  od.add(ObjectSpec(co::kInterpolationPeriod, 1, T::kUnsigned8, A::kReadWrite,
                    "interpolation period value")
             .init(1));
  od.add(ObjectSpec(co::kInterpolationPeriod, 2, T::kInteger8, A::kReadWrite,
                    "interpolation period exponent")
             .init(-3));
  // A label the integrator may write (drives keep such names; 0x1008 is const): the one object
  // a master can download by segmented SDO.
  od.add(ObjectSpec(kUserLabel, 0, T::kVisibleString, A::kReadWrite, "user label")
             .init_text("", kUserLabelBytes));
  od.add(ObjectSpec(0x6502, 0, T::kUnsigned32, A::kConst, "supported drive modes")
             .init(kSupportedModesCst));
  active_mode_ = c.initial_mode;
  device_.finish_configuration();
}

DriveEmulator::~DriveEmulator() = default;

// --- DeviceApplication -------------------------------------------------------------------------

void DriveEmulator::reset_application(std::int64_t now_ns) noexcept {
  if (last_ns_ < 0) last_ns_ = now_ns;  // later boots: the motor coasted while the drive was off
  nmt_ = NmtState::kBootUp;             // a reset node or power-on does not "leave operational"
  sm_.power_on();
  self_test_end_ns_ = now_ns + config_.self_test_ns;
  braking_ = false;
  tau_Nm_ = 0.0;
  mode_pending_ = false;
  active_mode_ = config_.initial_mode;
  fault_code_ = 0;
  if (boot_fault_code_ != 0) {
    sm_.force(DriveState::kFault);
    set_error_code(boot_fault_code_);
    boot_fault_pending_ = true;
  } else if (config_.self_test_ns == 0) {
    sm_.self_test_done();
  }
  update_outputs();
}

void DriveEmulator::booted(std::int64_t /*now_ns*/) noexcept {
  if (!boot_fault_pending_) return;
  boot_fault_pending_ = false;
  device_.raise_error(fault_code_);  // the boot cleared the active errors: this one is new
}

void DriveEmulator::advance(std::int64_t now_ns) noexcept {
  if (last_ns_ < 0) last_ns_ = now_ns;
  if (now_ns > last_ns_) {
    // A ramped brake changes between steps: the motor gets its mean (file comment).
    const bool ramp =
        sm_.state() == DriveState::kQuickStopActive && braking_ && brake_slope_Nm_s_ > 0.0;
    const double tau = ramp ? brake_torque_mean(last_ns_, now_ns) : tau_Nm_;
    motor_->apply_torque(tau, static_cast<double>(now_ns - last_ns_) * 1e-9);
    last_ns_ = now_ns;
  }
  const DriveState before = sm_.state();
  const bool braking_before = braking_;
  switch (sm_.state()) {
    case DriveState::kNotReadyToSwitchOn:
      if (now_ns >= self_test_end_ns_) sm_.self_test_done();
      break;
    case DriveState::kFaultReactionActive:
      if (now_ns >= fault_reaction_end_ns_) sm_.fault_reaction_done();
      break;
    case DriveState::kQuickStopActive:
      if (braking_) {
        const double w = motor_->velocity_rad_s();
        if (std::abs(w) <= config_.standstill_rad_s || w * brake_sign_ < 0.0) {
          braking_ = false;
          const auto opt = device_.od().get(quick_stop_option_);
          if (opt >= 1 && opt <= 4) sm_.quick_stop_done();
        }
      }
      break;
    default:
      break;
  }
  // The outputs are a function of the 402 state, braking, the dictionary's inputs and the motor
  // (update_outputs); every other path that changes an input refreshes them itself (written(),
  // the fault hooks, reset_application). So only a transition here or a moved motor can change
  // one: on most device steps nothing moved (the plant steps once per SYNC).
  bool mode_changed = false;
  if (mode_pending_ && now_ns >= mode_due_ns_) {  // the slow mode change is done
    mode_pending_ = false;
    mode_changed = true;
  }
  if (sm_.state() != before || braking_ != braking_before || mode_changed || motor_moved())
    update_outputs();
}

void DriveEmulator::nmt_changed(NmtState state, std::int64_t /*now_ns*/) noexcept {
  const bool left_operational = nmt_ == NmtState::kOperational && state != NmtState::kOperational;
  nmt_ = state;
  if (left_operational) abort_connection(emcy::kCommunication, false);
}

std::int64_t DriveEmulator::app_wakeup_ns() const noexcept {
  const std::int64_t mode = mode_pending_ ? mode_due_ns_ : kNever;
  switch (sm_.state()) {
    case DriveState::kNotReadyToSwitchOn:
      return std::min(mode, self_test_end_ns_);
    case DriveState::kFaultReactionActive:
      return std::min(mode, fault_reaction_end_ns_);
    default:
      return mode;
  }
}

std::uint32_t DriveEmulator::check_write(ObjectId id,
                                         std::span<const std::uint8_t> value) noexcept {
  if (id == mode_) {
    const std::int64_t m = decode_integer(DataType::kInteger8, value);
    return m == co::kModeCyclicSyncTorque ? 0U : std::uint32_t{co::kAbortValueRange};
  }
  return 0;
}

void DriveEmulator::written(ObjectId id, std::int64_t now_ns) noexcept {
  if (id == mode_ && config_.mode_change_ns > 0) {
    // A slow drive: the new mode takes effect (and shows in 0x6061) mode_change_ns later.
    const auto m = static_cast<std::int8_t>(device_.od().get(mode_));
    if (m == active_mode_) {
      mode_pending_ = false;
    } else if (!mode_pending_) {
      mode_pending_ = true;
      mode_due_ns_ = now_ns + config_.mode_change_ns;
    }
  }
  if (id == controlword_) {
    const auto cw = static_cast<std::uint16_t>(device_.od().get(controlword_));
    after_transition(sm_.on_controlword(cw, conditions()));
  }
  update_outputs();
}

bool DriveEmulator::before_tpdo(std::int64_t /*now_ns*/) noexcept {
  if (motor_moved()) update_outputs();  // current otherwise (see advance)
  return true;
}

void DriveEmulator::heartbeat_lost(std::uint8_t /*node*/, std::int64_t /*now_ns*/) noexcept {
  abort_connection(emcy::kHeartbeat, true);
}

void DriveEmulator::rpdo_timeout(int /*n*/, std::int64_t /*now_ns*/) noexcept {
  abort_connection(emcy::kRpdoTimeout, true);
}

void DriveEmulator::heartbeat_resumed(std::uint8_t /*node*/, std::int64_t /*now_ns*/) noexcept {
  connection_back(emcy::kHeartbeat);
}

void DriveEmulator::rpdo_resumed(int /*n*/, std::int64_t /*now_ns*/) noexcept {
  connection_back(emcy::kRpdoTimeout);
}

void DriveEmulator::connection_back(std::uint16_t code) noexcept {
  // A warning ends with its cause; the same code as the latched fault waits for a fault reset.
  const DriveState s = sm_.state();
  const bool latched = (s == DriveState::kFault || s == DriveState::kFaultReactionActive) &&
                       fault_code_ == code;
  if (!latched) device_.clear_error(code);
}

void DriveEmulator::set_error_code(std::uint16_t code) noexcept {
  fault_code_ = code;
  if (error_code_ != kNoObject) device_.od().set(error_code_, code);
}

void DriveEmulator::abort_connection(std::uint16_t code, bool emcy) noexcept {
  const DriveState s = sm_.state();
  const bool power_stage = s == DriveState::kReadyToSwitchOn || s == DriveState::kSwitchedOn ||
                           s == DriveState::kOperationEnabled || s == DriveState::kQuickStopActive;
  const std::int64_t configured = abort_option_ != kNoObject ? device_.od().get(abort_option_)
                                                             : config_.abort_connection_option;
  const std::int64_t option = power_stage ? configured : 0;
  if (option == 1) {
    fault(code);  // sends EMCY code itself
    return;
  }
  if (emcy) raise_emcy(code);
  if (option == 2) after_transition(sm_.disable_voltage());
  if (option == 3) after_transition(sm_.quick_stop());
  update_outputs();
}

// --- Internals ---------------------------------------------------------------------------------

Cia402StateMachine::Conditions DriveEmulator::conditions() const noexcept {
  Cia402StateMachine::Conditions c;
  c.main_voltage = voltage_;
  const auto opt = device_.od().get(quick_stop_option_);
  c.quick_stop_holds = opt >= 5 && opt <= 8;
  c.fault_reset_works = !sticky_fault_;
  return c;
}

void DriveEmulator::after_transition(int transition) noexcept {
  switch (transition) {
    case 11: {
      const double w = motor_->velocity_rad_s();
      brake_sign_ = w > 0.0 ? 1.0 : (w < 0.0 ? -1.0 : 0.0);
      brake_tau0_Nm_ = tau_Nm_;  // what operation enabled applied until now
      brake_slope_Nm_s_ =
          torque_slope_ != kNoObject
              ? static_cast<double>(device_.od().get(torque_slope_)) * 1e-3 * rated_Nm()
              : 0.0;
      brake_start_ns_ = device_.now_ns();
      braking_ = true;
      const auto opt = device_.od().get(quick_stop_option_);
      if (opt == 0) {  // disable drive function: coast
        braking_ = false;
        sm_.quick_stop_done();
      } else if (std::abs(w) <= config_.standstill_rad_s) {
        // Already at a standstill (e.g. enabled a moment ago): nothing to brake, the quick
        // stop is over at once. Braking on with τ_b = 0 (sign 0) let gravity spin the motor
        // up with the brake released until the master's timeout (stop 26's soak).
        braking_ = false;
        if (opt >= 1 && opt <= 4) sm_.quick_stop_done();
      }
      break;
    }
    case 12:
    case 16:
      braking_ = false;
      break;
    case 15: {
      const std::uint16_t code = fault_code_;
      set_error_code(0);
      device_.clear_error(code);
      break;
    }
    default:
      break;
  }
}

void DriveEmulator::fault(std::uint16_t code) noexcept {
  if (sm_.fault() == 0) return;
  braking_ = false;
  set_error_code(code);
  device_.raise_error(code);
  fault_reaction_end_ns_ = device_.now_ns() + config_.fault_reaction_ns;
  if (config_.fault_reaction_ns == 0) sm_.fault_reaction_done();
  update_outputs();
}

void DriveEmulator::inject_fault(std::uint16_t code) noexcept { fault(code); }

void DriveEmulator::raise_emcy(std::uint16_t code) noexcept { device_.raise_error(code); }

void DriveEmulator::clear_emcy(std::uint16_t code) noexcept { device_.clear_error(code); }

void DriveEmulator::set_main_voltage(bool present) noexcept {
  if (present == voltage_) return;
  voltage_ = present;
  if (!present) {
    after_transition(sm_.disable_voltage());
    device_.raise_error(emcy::kUnderVoltage);
  } else {
    device_.clear_error(emcy::kUnderVoltage);
  }
  update_outputs();
}

void DriveEmulator::report_mode(std::optional<std::int8_t> mode) noexcept {
  reported_mode_ = mode;
  update_outputs();
}

double DriveEmulator::rated_Nm() const noexcept {
  return static_cast<double>(device_.od().get(rated_torque_)) * 1e-3;
}

double DriveEmulator::max_Nm() const noexcept {
  return static_cast<double>(device_.od().get(max_torque_)) * 1e-3 * rated_Nm();
}

double DriveEmulator::brake_torque_at(std::int64_t t_ns) const noexcept {
  const double target = -brake_sign_ * max_Nm();
  if (brake_slope_Nm_s_ <= 0.0) return target;
  const double step = brake_slope_Nm_s_ * static_cast<double>(t_ns - brake_start_ns_) * 1e-9;
  return brake_tau0_Nm_ + std::clamp(target - brake_tau0_Nm_, -step, step);
}

double DriveEmulator::brake_torque_mean(std::int64_t a_ns, std::int64_t b_ns) const noexcept {
  // τ(t) = τ0 + d·u(t), u(t) = min(k·t, D) with t from the start [s], k the slope, D = |τb − τ0|:
  // the mean of u over [a, b] from its antiderivative U (a parabola, then a line).
  const double target = -brake_sign_ * max_Nm();
  const double gap = target - brake_tau0_Nm_;
  const double D = std::abs(gap), k = brake_slope_Nm_s_;
  if (k <= 0.0 || b_ns <= a_ns) return brake_torque_at(b_ns);
  const double t_full = D / k;  // [s] after the start
  const auto U = [&](double t) {
    t = std::max(t, 0.0);
    return t <= t_full ? 0.5 * k * t * t : 0.5 * k * t_full * t_full + D * (t - t_full);
  };
  const double a = static_cast<double>(a_ns - brake_start_ns_) * 1e-9;
  const double b = static_cast<double>(b_ns - brake_start_ns_) * 1e-9;
  const double mean_u = (U(b) - U(a)) / (b - a);
  return brake_tau0_Nm_ + (gap < 0.0 ? -mean_u : mean_u);
}

void DriveEmulator::update_outputs() noexcept {
  ObjectDictionary& od = device_.od();
  const DriveState s = sm_.state();
  if (!mode_pending_) active_mode_ = static_cast<std::int8_t>(od.get(mode_));
  od.set(mode_display_, reported_mode_ ? *reported_mode_ : active_mode_);
  const bool cst = active_mode_ == co::kModeCyclicSyncTorque;

  double tau = 0.0;
  limited_ = false;
  if (s == DriveState::kOperationEnabled && cst) {
    const std::int64_t target = od.get(target_torque_);
    const std::int64_t lim = od.get(max_torque_);
    const std::int64_t clamped = std::clamp(target, -lim, lim);
    limited_ = clamped != target;
    tau = static_cast<double>(clamped) * 1e-3 * rated_Nm();
  } else if (s == DriveState::kQuickStopActive && braking_) {
    tau = brake_torque_at(device_.now_ns());
  }
  tau_Nm_ = tau;
  od.set(torque_actual_, round_clamp(tau / rated_Nm() * 1000.0, -32768, 32767));

  std::uint16_t sw = statusword_state_bits(s) | co::kSwRemote;
  if (voltage_) sw |= co::kSwVoltageEnabled;
  if (!voltage_) sw |= co::kSwWarning;
  if (limited_) sw |= co::kSwInternalLimit;
  if (s == DriveState::kOperationEnabled && cst) sw |= 0x1000;  // drive follows the command value
  // CiA 402 statusword bit 10 in quick stop active: set once the quick stop is over and the
  // drive halted (options 5–8 stay there; 1–4 leave for switch on disabled at that moment).
  if (s == DriveState::kQuickStopActive && !braking_) sw |= co::kSwTargetReached;
  od.set(statusword_, sw);

  const double cpr = static_cast<double>(config_.counts_per_rev);
  out_q_rad_ = motor_->position_rad();
  out_w_rad_s_ = motor_->velocity_rad_s();
  const std::int64_t counts =
      round_clamp(out_q_rad_ / kTwoPi * cpr, std::numeric_limits<std::int64_t>::min() / 2,
                  std::numeric_limits<std::int64_t>::max() / 2);
  // 0x6064 wraps like a 32-bit encoder counter.
  od.set(position_, static_cast<std::int32_t>(static_cast<std::uint32_t>(
                        static_cast<std::uint64_t>(counts) & 0xFFFFFFFFU)));
  od.set(velocity_,
         round_clamp(out_w_rad_s_ / kTwoPi * cpr, std::numeric_limits<std::int32_t>::min(),
                     std::numeric_limits<std::int32_t>::max()));
}

std::uint16_t DriveEmulator::statusword() const noexcept {
  return static_cast<std::uint16_t>(device_.od().get(statusword_));
}

std::int8_t DriveEmulator::mode() const noexcept {
  return static_cast<std::int8_t>(device_.od().get(mode_));
}

std::int8_t DriveEmulator::mode_display() const noexcept {
  return static_cast<std::int8_t>(device_.od().get(mode_display_));
}

std::uint16_t DriveEmulator::error_code() const noexcept { return fault_code_; }

std::int32_t DriveEmulator::position_counts() const noexcept {
  return static_cast<std::int32_t>(device_.od().get(position_));
}

}  // namespace ilcan::sim
