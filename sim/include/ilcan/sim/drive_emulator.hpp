// A CiA 402 servo drive in cyclic synchronous torque mode, emulated on any CanBus (a SimPort, or
// a SocketCanBus on vcan): CANopen slave (canopen_device.hpp), the device control state
// machine (cia402_state_machine.hpp) and a motor behind it (motor_model.hpp).
//
// Torque law: in operation enabled with mode 10 (CST) the motor gets
//   τ = clamp(0x6071, ±0x6072) · 0.001 · 0x6076 · 0.001      [Nm]  (0.1 % units, rated in mNm)
// held from one event to the next; everywhere else τ = 0 (the motor coasts) except during a quick
// stop, which brakes (below). Actual values: 0x6064 = round(q · cpr / 2π) [counts] (wraps as
// I32), 0x606C = round(ω · cpr / 2π) [counts/s], 0x6077 = τ applied [0.1 % of rated].
//
// Statusword: the state bits | 0x0010 voltage enabled (main voltage present) | 0x0080 warning
// (main voltage missing) | 0x0200 remote (always) | 0x0400 target reached (in quick stop
// active once its brake reached a standstill, CiA 402) | 0x0800 internal limit (target clamped
// by 0x6072) | 0x1000 "drive follows the command value" (operation enabled in CST).
// E.g. switch on disabled 0x0250, ready 0x0231, switched on 0x0233, operation enabled in CST
// 0x1237, quick stop active 0x0217, fault reaction active 0x021F, fault 0x0218.
//
// Modes (0x6060): only 10 (CST) is accepted; any other value aborts the SDO with 0x06090030
// (and is dropped from an RPDO). 0x6060 starts at DriveConfig::initial_mode (default 0: no mode,
// no torque until the master selects CST). 0x6061 follows 0x6060 at once. 0x6502 = 0x200.
//
// Quick stop option 0x605A (I16 0..8): 0 → switch on disabled at once (coast); 1..4 → brake,
// then switch on disabled (12); 5..8 → brake and stay in quick stop active (16 allowed). Every
// braking option brakes toward τ_b = −sign(ω₀) · 0x6072 (ω₀: the speed when the quick stop
// began) until |ω| <= standstill_rad_s or ω changes sign; then τ = 0.
// Torque slope 0x6087 (U32 rw [0.1 % of rated torque per s], default DriveConfig::torque_slope
// = 0 = no limit) shapes that brake: 0 → τ = τ_b from the quick stop's first instant; s > 0 →
// τ(t) = τ₀ + clamp(τ_b − τ₀, ±s · 0.001 · rated · (t − t₀)) [Nm], a ramp at s from τ₀, the
// torque applied when the quick stop began (at t₀), to τ_b. Over each step the motor gets the
// ramp's mean (the exact impulse); 0x6077 and torque_Nm() show its value at the step. The value
// is read when the quick stop begins.
// Quick stop deceleration 0x6085 (U32 rw [counts/s^2], default 0xFFFFFFFF = no limit, from
// DriveConfig::quick_stop_deceleration): stored and read back only. A CST drive stops on torque
// (0x6072 shaped by 0x6087); the emulator has no velocity ramp for 0x6085 to bound.
//
// Errors and EMCY as canopen_device.hpp says (0x1001 = the active errors; one EMCY per error;
// the error-reset EMCY when one clears: a heartbeat or RPDO back, main voltage back).
// Fault: EMCY <code> (0x1001 with the code's bits), 0x603F = code, then fault reaction
// active (coast) for fault_reaction_ns, then fault. Fault reset (rising edge of controlword
// bit 7) → switch on disabled, 0x603F = 0, the fault's error cleared: EMCY 0x0000 with the
// remaining errors in 0x1001 (0 when none).
//
// Abort connection (0x6007, I16 rw 0..3, default DriveConfig::abort_connection_option = 1):
// the drive stops itself when it loses its master, on any of
//   - heartbeat lost: the 0x1016 consumer (off by default; canopen_device.hpp) timed out:
//     EMCY 0x8130, reaction code 0x8130;
//   - RPDO deadline: no RPDO n within 0x1400+n-1:05 [ms] (off by default; canopen_device.hpp):
//     EMCY 0x8250, reaction code 0x8250;
//   - NMT leaves operational (NMT stop, enter pre-operational, reset communication; CiA 402):
//     no EMCY of its own, reaction code 0x8100. Reset node resets the application anyway
//     (switch on disabled, no reaction).
// The reaction (0x6007 read at the event) applies only while the power stage is on or could be
// switched on — ready to switch on, switched on, operation enabled, quick stop active:
//   0  none (the EMCY above only);
//   1  fault with the reaction code: EMCY code, 0x603F = code, fault reaction, fault;
//   2  the EMCY, then disable voltage: switch on disabled (7 / 9 / 10 / 12), the motor coasts;
//   3  the EMCY, then quick stop: operation enabled → quick stop active (11; 0x605A and 0x6087
//      as for a commanded quick stop), ready / switched on → switch on disabled (7 / 10), quick
//      stop active goes on.
// In not ready to switch on, switch on disabled, fault reaction active and fault there is
// nothing to stop: the EMCY only (heartbeat, RPDO deadline), nothing for NMT. An EMCY goes out
// in pre-operational and operational only (CiA 301), so the reactions to an NMT stop are silent
// (a fault still sets 0x603F and 0x1001). A heartbeat loss is reported once per loss, an RPDO
// deadline once per expiry; both are re-armed by the next heartbeat / RPDO.
//
// The following-error window 0x6065 is kept but not monitored (CST has no position demand);
// inject_fault(0x8611) stands in for a following error.
// Also there: 0x6502 supported modes (CST), 0x608F encoder resolution (counts_per_rev / 1 rev),
// 0x60C2 interpolation period (stored, not used), 0x2000 user label (VISIBLE_STRING rw, at
// most 32 bytes: written and read by segmented SDO).
//
// The actual values and the statusword are refreshed whenever an input changes: a write through
// SDO or RPDO, a fault hook, a 402 transition, a motor that moved since they were last written
// (a device step that changes none of these leaves them as they are). A value set directly in
// od() bypasses the drive, as it does for the controlword.
// Cyclic calls (step, the fault hooks, the observers) are noexcept and allocation-free; the
// constructor allocates and throws.
#pragma once

#include <cstdint>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "ilcan/drivers/can_bus.hpp"
#include "ilcan/sim/canopen_device.hpp"
#include "ilcan/sim/cia402_state_machine.hpp"
#include "ilcan/sim/motor_model.hpp"

namespace ilcan::sim {

//! Configuration of one emulated drive.
struct DriveConfig {
  // CANopen
  std::uint8_t node_id = 1;                     //!< node id 1..127
  std::size_t iface = 0;                        //!< interface of the CanBus the drive uses
  std::uint16_t heartbeat_ms = 0;               //!< 0x1017 default [ms], 0 = off
  std::int64_t sdo_timeout_ns = 1'000'000'000;  //!< stalled segmented SDO timeout [ns]
  std::string device_name = "ilcan sim drive";  //!< 0x1008
  Identity identity{0x000004C1, 0x00000402, 0x00010000, 1};  //!< 0x1018 (made-up ids)
  //! Start with the default mapping (RPDO1, TPDO1 valid; TPDO2 mapped, not valid); false: every
  //! PDO not valid and unmapped, the master must configure them.
  bool default_pdo_mapping = true;

  // Drive
  std::uint32_t counts_per_rev = 1U << 17;       //!< encoder resolution at the motor [counts/rev]
  std::uint32_t rated_torque_mNm = 1000;         //!< 0x6076 [mNm]
  //! 0x6091 gear ratio = motor revolutions (sub 1) per shaft revolutions (sub 2), as the plant's
  //! gear (DeviceRig: from the joint's gear_ratio).
  std::uint32_t gear_motor_revs = 1;
  std::uint32_t gear_shaft_revs = 1;
  std::uint16_t max_torque = 3000;               //!< 0x6072 default [0.1 % of rated]
  std::uint32_t following_error_window = 10000;  //!< 0x6065 default [counts]
  std::int16_t quick_stop_option = 2;            //!< 0x605A default, 0..8
  std::int16_t abort_connection_option = 1;      //!< 0x6007 default, 0..3
  std::size_t consumer_heartbeats = 1;           //!< entries of 0x1016, 1..8 (all off)
  std::uint32_t quick_stop_deceleration = 0xFFFFFFFFU;  //!< 0x6085 default [counts/s^2]
  std::uint32_t torque_slope = 0;  //!< 0x6087 default [0.1 % of rated per s], 0 = no ramp
  std::int8_t initial_mode = 0;    //!< 0x6060 at power-on (0 or 10)
  std::int64_t self_test_ns = 0;   //!< not ready to switch on lasts [ns]
  std::int64_t fault_reaction_ns = 1'000'000;  //!< fault reaction active lasts [ns]
  double standstill_rad_s = 0.05;              //!< a quick stop is done below this speed [rad/s]
  FirstOrderMotor::Params motor{};             //!< the built-in motor (no MotorModel given)

  // Vendor quirks (tests of the master; the defaults are a well-behaved drive)
  //! Optional objects the drive lacks (SDO: 0x06020000): any of 0x6007, 0x603F, 0x6065,
  //! 0x6085, 0x6087, 0x608F, 0x6091, 0x60C2, 0x6502. Without 0x6007 the drive reacts as
  //! abort_connection_option says; without 0x6087 a quick stop brakes at once.
  std::vector<std::uint16_t> absent_objects;
  //! A mode change (0x6060 written) takes effect and shows in 0x6061 this long after [ns];
  //! 0 = at once. Until then the drive runs in its old mode (no CST torque).
  std::int64_t mode_change_ns = 0;
  //! Most entries one PDO mapping takes (1..8): a larger count aborts 0x06040042.
  std::size_t max_mapped_objects = 8;
};

//! The default PDO mapping of the emulated drive (what many drives ship with).
namespace drive_pdo {
//! RPDO1: controlword U16 + target torque I16 (4 bytes).
inline constexpr std::uint32_t kRpdo1[] = {0x60400010, 0x60710010};
//! TPDO1: statusword U16 + position actual I32 + torque actual I16 (8 bytes).
inline constexpr std::uint32_t kTpdo1[] = {0x60410010, 0x60640020, 0x60770010};
//! TPDO2: velocity actual I32 (4 bytes), not valid by default.
inline constexpr std::uint32_t kTpdo2[] = {0x606C0020};
}  // namespace drive_pdo

//! The emulated drive.
//! 0x6091 for a gear ratio: (motor, shaft) revolutions with the smallest shaft count up to
//! 1000 that gives it to 1e-9 (else the nearest with 1000 shaft revolutions).
[[nodiscard]] std::pair<std::uint32_t, std::uint32_t> gear_ratio_revolutions(double gear_ratio);

class DriveEmulator final : private DeviceApplication {
 public:
  //! motor: the physics (not owned, must outlive the drive); nullptr uses a FirstOrderMotor
  //! built from config.motor. @throws std::invalid_argument for a bad configuration (what,
  //! expected, found), including the CanopenDevice checks.
  DriveEmulator(drivers::CanBus& bus, const DriveConfig& config, MotorModel* motor = nullptr);
  ~DriveEmulator() override;
  DriveEmulator(const DriveEmulator&) = delete;
  DriveEmulator& operator=(const DriveEmulator&) = delete;

  //! Runs the drive up to now_ns [ns]: motor, timers, frames (see CanopenDevice::step).
  void step(std::int64_t now_ns) noexcept { device_.step(now_ns); }
  //! When the drive next needs a step for a timer [ns] (kNever if none). The motor wants
  //! stepping at the control rate anyway.
  [[nodiscard]] std::int64_t next_wakeup_ns() const noexcept { return device_.next_wakeup_ns(); }

  // --- Observers -------------------------------------------------------------------------------
  [[nodiscard]] DriveState state() const noexcept { return sm_.state(); }
  [[nodiscard]] int last_transition() const noexcept { return sm_.last_transition(); }
  [[nodiscard]] std::uint16_t statusword() const noexcept;
  [[nodiscard]] std::uint16_t controlword() const noexcept { return sm_.controlword(); }
  [[nodiscard]] NmtState nmt_state() const noexcept { return device_.nmt_state(); }
  [[nodiscard]] std::int8_t mode() const noexcept;                     //!< 0x6060
  [[nodiscard]] std::int8_t mode_display() const noexcept;             //!< 0x6061 as reported
  [[nodiscard]] std::uint16_t error_code() const noexcept;             //!< 0x603F
  [[nodiscard]] double torque_Nm() const noexcept { return tau_Nm_; }  //!< applied now [Nm]
  //! In quick stop active: the quick stop's brake still runs (false once at a standstill).
  [[nodiscard]] bool quick_stop_braking() const noexcept { return braking_; }
  [[nodiscard]] std::int32_t position_counts() const noexcept;         //!< 0x6064 [counts]
  [[nodiscard]] const MotorModel& motor() const noexcept { return *motor_; }
  [[nodiscard]] const DriveConfig& config() const noexcept { return config_; }
  [[nodiscard]] CanopenDevice& device() noexcept { return device_; }
  [[nodiscard]] const CanopenDevice& device() const noexcept { return device_; }
  [[nodiscard]] ObjectDictionary& od() noexcept { return device_.od(); }

  // --- Fault injection (for tests of the master) -----------------------------------------------
  //! Communication faults: SDO silent, heartbeats stopped, TPDO of a wrong length, mute.
  [[nodiscard]] CommFaults& comm_faults() noexcept { return device_.faults(); }
  //! A drive fault now: EMCY code (e.g. 0x2310 over-current, 0x8611 following error), fault
  //! reaction, fault. Ignored in fault reaction active and fault.
  void inject_fault(std::uint16_t code) noexcept;
  //! An error (a warning) without a state change: EMCY code with 0x1001, once per event.
  void raise_emcy(std::uint16_t code) noexcept;
  //! The warning code ends: error-reset EMCY 0x0000 with the remaining errors in 0x1001.
  void clear_emcy(std::uint16_t code) noexcept;
  //! Main (DC link) voltage. Losing it leaves operation enabled on its own: → switch on
  //! disabled (transition 7/9/10/12), statusword bit 4 clear and warning bit 7 set, EMCY 0x3220;
  //! switch on (3) is refused until it is back, then EMCY 0x0000 (0x1001: the errors left).
  void set_main_voltage(bool present) noexcept;
  //! 0x6061 reports this mode instead of the real one; nullopt: the truth again.
  void report_mode(std::optional<std::int8_t> mode) noexcept;
  //! From the next boot on, the drive comes up in fault with EMCY code (0: boots normally).
  void set_boot_fault(std::uint16_t code) noexcept { boot_fault_code_ = code; }
  //! Fault reset does nothing while true (a fault that persists).
  void set_sticky_fault(bool sticky) noexcept { sticky_fault_ = sticky; }
  //! Powers the drive off (silent) or on (boots at the next step). The motor keeps moving.
  void set_power(bool on) noexcept { device_.set_power(on); }

 private:
  // DeviceApplication
  void reset_application(std::int64_t now_ns) noexcept override;
  void booted(std::int64_t now_ns) noexcept override;
  void advance(std::int64_t now_ns) noexcept override;
  std::uint32_t check_write(ObjectId id, std::span<const std::uint8_t> value) noexcept override;
  void written(ObjectId id, std::int64_t now_ns) noexcept override;
  bool before_tpdo(std::int64_t now_ns) noexcept override;
  void heartbeat_lost(std::uint8_t node, std::int64_t now_ns) noexcept override;
  void rpdo_timeout(int n, std::int64_t now_ns) noexcept override;
  void heartbeat_resumed(std::uint8_t node, std::int64_t now_ns) noexcept override;
  void rpdo_resumed(int n, std::int64_t now_ns) noexcept override;
  //! The heartbeat or RPDO is back: the warning code clears (not a latched fault's).
  void connection_back(std::uint16_t code) noexcept;
  //! 0x603F (when the drive has it) and the latched fault code.
  void set_error_code(std::uint16_t code) noexcept;
  void nmt_changed(NmtState state, std::int64_t now_ns) noexcept override;
  [[nodiscard]] std::int64_t app_wakeup_ns() const noexcept override;

  void fault(std::uint16_t code) noexcept;
  //! The 0x6007 reaction to a lost connection (file comment); emcy: send EMCY code first.
  void abort_connection(std::uint16_t code, bool emcy) noexcept;
  //! Torque of the quick stop brake at t_ns [Nm] and its mean over [a_ns, b_ns] [Nm].
  [[nodiscard]] double brake_torque_at(std::int64_t t_ns) const noexcept;
  [[nodiscard]] double brake_torque_mean(std::int64_t a_ns, std::int64_t b_ns) const noexcept;
  void after_transition(int transition) noexcept;
  void update_outputs() noexcept;
  //! True when the motor is not where the last update_outputs() read it (NaN: always).
  [[nodiscard]] bool motor_moved() const noexcept {
    return motor_->position_rad() != out_q_rad_ || motor_->velocity_rad_s() != out_w_rad_s_;
  }
  [[nodiscard]] Cia402StateMachine::Conditions conditions() const noexcept;
  [[nodiscard]] double rated_Nm() const noexcept;
  [[nodiscard]] double max_Nm() const noexcept;

  DriveConfig config_;
  std::unique_ptr<FirstOrderMotor> own_motor_;
  MotorModel* motor_;
  CanopenDevice device_;
  Cia402StateMachine sm_;

  // Objects the cyclic path touches.
  ObjectId controlword_ = kNoObject, statusword_ = kNoObject, error_code_ = kNoObject;
  ObjectId mode_ = kNoObject, mode_display_ = kNoObject, quick_stop_option_ = kNoObject;
  ObjectId abort_option_ = kNoObject, position_ = kNoObject, velocity_ = kNoObject;
  ObjectId target_torque_ = kNoObject, max_torque_ = kNoObject, rated_torque_ = kNoObject;
  ObjectId torque_actual_ = kNoObject, torque_slope_ = kNoObject;

  double tau_Nm_ = 0.0;                       //!< torque applied until the next event [Nm]
  bool limited_ = false;                      //!< target clamped by 0x6072
  bool voltage_ = true;                       //!< main voltage present
  bool braking_ = false;                      //!< quick stop function running
  double brake_sign_ = 0.0;                   //!< sign of ω when the quick stop began
  double brake_tau0_Nm_ = 0.0;                //!< torque applied when it began [Nm]
  double brake_slope_Nm_s_ = 0.0;             //!< 0x6087 then [Nm/s], 0 = no ramp
  std::int64_t brake_start_ns_ = 0;           //!< when it began [ns]
  NmtState nmt_ = NmtState::kUnknown;         //!< NMT state as last told (nmt_changed)
  std::int64_t last_ns_ = -1;                 //!< time the motor was advanced to [ns]
  std::int64_t self_test_end_ns_ = 0;         //!< not ready → switch on disabled at [ns]
  std::int64_t fault_reaction_end_ns_ = 0;    //!< fault reaction → fault at [ns]
  std::optional<std::int8_t> reported_mode_;  //!< wrong 0x6061 (fault hook)
  std::uint16_t boot_fault_code_ = 0;         //!< boot in fault with this EMCY (fault hook)
  bool boot_fault_pending_ = false;           //!< EMCY of the boot fault not sent yet
  bool sticky_fault_ = false;                 //!< fault reset refused (fault hook)
  std::uint16_t fault_code_ = 0;              //!< latched fault code (0x603F) [code]
  std::int8_t active_mode_ = 0;               //!< the mode the drive runs (0x6061)
  bool mode_pending_ = false;                 //!< a slow mode change is under way
  std::int64_t mode_due_ns_ = 0;              //!< it takes effect at [ns]
  //! The motor angle [rad] and speed [rad/s] the actual values were last computed from.
  double out_q_rad_ = std::numeric_limits<double>::quiet_NaN();
  double out_w_rad_s_ = std::numeric_limits<double>::quiet_NaN();
};

}  // namespace ilcan::sim
