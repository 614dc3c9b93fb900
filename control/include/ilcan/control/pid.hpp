// Discrete PID of one joint, on the motor side (Real-time controller issue): the feedback
// controller C of the method paper's Fig. 1, closed around the table's motor-side reference
// q̄_md and the drive's motor position q_m, with the table's feedforward torque added.
#pragma once

#include <cstdint>

#include "ilcan/config/robot_config.hpp"

namespace ilcan::control {

//! What the last Pid::step() did.
enum class PidStatus : std::uint8_t {
  kOk = 0,     //!< output within ±output_limit_Nm
  kSaturated,  //!< output clamped to ±output_limit_Nm (integration held if it would wind up)
  kNonFinite,  //!< an input was NaN or Inf: output 0 Nm, state unchanged (the caller must stop)
};

//! The parts of the last output, for telemetry and tests.
struct PidTerms {
  double error_rad = 0;           //!< e = reference − measured, motor side [rad]
  double p_Nm = 0;                //!< proportional term kp e [Nm]
  double i_Nm = 0;                //!< integral term (after both anti-windup rules) [Nm]
  double d_Nm = 0;                //!< filtered derivative term [Nm]
  double feedforward_Nm = 0;      //!< feedforward torque passed in [Nm]
  double unclamped_Nm = 0;        //!< p + i + d + feedforward before the output clamp [Nm]
  double output_Nm = 0;           //!< the clamped output [Nm]
  bool integral_limited = false;  //!< the integral sits at ±integral_limit_Nm
  bool integration_held = false;  //!< this step's increment was dropped (output would clamp)
};

//! Discrete parallel-form PID with a filtered derivative, anti-windup and an output clamp.
//!
//! Every period T, with reference r (q̄_md) and measurement y (q_m), both motor side [rad]:
//!
//!     e_k = r_k − y_k
//!     p_k = kp e_k
//!     i_k = clamp( i_{k−1} + ki T e_k , ±integral_limit_Nm )     held when it would wind up
//!     d_k = a d_{k−1} + b (e_k − e_{k−1}),   a = τ/(τ+T),  b = kd/(τ+T),  τ = 1/(2π f_d)
//!     u_k = clamp( p_k + i_k + d_k + τ_ff,k , ±output_limit_Nm )
//!
//! i.e. s → (1 − z⁻¹)/T (backward Euler) in both the integrator and the derivative filter
//! kd s / (1 + s/ω_d):
//!
//!     C(z) = kp + ki T / (1 − z⁻¹) + kd (1 − z⁻¹) / ((τ + T) − τ z⁻¹)
//!
//! Why backward Euler for the derivative filter: its pole a = τ/(τ+T) lies in [0, 1) for every
//! cut-off, so the filtered derivative never rings. Tustin's pole (2τ − T)/(2τ + T) turns
//! negative above f_s/π (318 Hz at 1 kHz; the configuration allows up to 100 kHz) and then
//! alternates sign at Nyquist — on exactly the encoder-quantization noise the filter is there
//! to remove. As f_d → ∞ it degrades gracefully to the plain difference kd (e_k − e_{k−1})/T.
//!
//! Why the derivative acts on the error, not the measurement: the ILC design (eq. 14–27) treats
//! the feedback as one linear C(z) on e, so the learned reference update r_q must see the same
//! C(z) as the measurement does; with derivative-on-measurement the reference would pass a
//! different transfer function than the one the learning filters assume. The usual argument
//! for derivative-on-measurement, the kick on a reference step, does not apply: the references
//! are smooth tables played from their first sample. To avoid a kick on the first cycle after
//! reset() (the robot need not sit exactly on the reference), the first step takes e_{k−1} = e_k.
//!
//! Anti-windup, both rules of the issue: (1) the integral is clamped to ±integral_limit_Nm
//! (0 disables the integral action); (2) conditional integration: when the output would clamp
//! and this step's increment ki T e_k pushes further into the clamp, the increment is dropped
//! and i holds; increments that pull the output out of the clamp are kept. So after a long
//! saturation the integral is no larger than when the clamp was reached, and the output leaves
//! the clamp as soon as p + i + d + τ_ff does.
//!
//! The period is fixed at construction. step() and reset() are noexcept, allocation-free and
//! lock-free; the object is a few doubles, so an std::array of them per robot is natural.
class Pid {
 public:
  //! A PID with zero gains and a zero output limit: always outputs 0 Nm. Assign a real one.
  Pid() noexcept = default;

  //! @param gains            kp [Nm/rad], ki [Nm/(rad s)], kd [Nm s/rad], derivative filter
  //!                         cut-off f_d [Hz], integral limit [Nm]
  //! @param period_s         control period T [s]
  //! @param output_limit_Nm  output clamp u_max [Nm], e.g. the joint's torque limit
  //! @throws std::invalid_argument when T or u_max is not finite and > 0, a gain or the
  //!         integral limit is negative or not finite, or f_d is not finite and > 0; the
  //!         message says which, what was expected and what was found.
  Pid(const config::PidGains& gains, double period_s, double output_limit_Nm);

  //! The PID of a joint: its gains, output clamp at its torque limit. @throws as above,
  //! with the joint's name in the message.
  [[nodiscard]] static Pid for_joint(const config::JointConfig& joint, double period_s);

  //! One control period. Returns the motor torque command [Nm], clamped to ±u_max; status()
  //! and terms() describe it. A NaN/Inf input returns 0 Nm with PidStatus::kNonFinite and
  //! leaves the state untouched.
  //! @param reference_rad   motor-side reference q̄_md [rad]
  //! @param measured_rad    measured motor position q_m [rad]
  //! @param feedforward_Nm  feedforward torque τ_ff [Nm], added inside the clamp
  //! @param periods         control periods since the last step (> 1 after the loop skipped
  //!                         periods): the integral grows by ki·periods·T·e_k and the
  //!                         derivative sees (e_k − e_{k−1}) / periods, so a late cycle is
  //!                         integrated over the time that really passed; ≤ 0 is taken as 1
  double step(double reference_rad, double measured_rad, double feedforward_Nm = 0.0,
              double periods = 1.0) noexcept;

  //! Forgets the integral, the derivative filter state and the previous error.
  void reset() noexcept;
  //! The reference changes discontinuously (a controlled halt replaces the table's reference
  //! by the position it stopped at): takes error_rad, the error against the new reference now,
  //! as the previous error, so the next step's derivative sees the motion only, not the jump.
  //! The integral and the derivative filter state are kept.
  void rebase(double error_rad) noexcept {
    e_prev_ = error_rad;
    primed_ = true;
  }

  [[nodiscard]] PidStatus status() const noexcept { return status_; }  //!< of the last step
  [[nodiscard]] bool saturated() const noexcept { return status_ == PidStatus::kSaturated; }
  [[nodiscard]] const PidTerms& terms() const noexcept { return terms_; }  //!< of the last step
  [[nodiscard]] double integral_Nm() const noexcept { return i_; }         //!< integral term [Nm]

  [[nodiscard]] const config::PidGains& gains() const noexcept { return gains_; }
  [[nodiscard]] double period_s() const noexcept { return period_s_; }      //!< T [s]
  [[nodiscard]] double output_limit_Nm() const noexcept { return u_max_; }  //!< u_max [Nm]
  [[nodiscard]] double filter_pole() const noexcept { return a_; }          //!< a = τ/(τ+T) [1]

 private:
  config::PidGains gains_{};  //!< as given
  double period_s_ = 1e-3;    //!< T [s]
  double u_max_ = 0;          //!< output clamp [Nm]
  double i_max_ = 0;          //!< integral clamp [Nm]
  double ki_T_ = 0;           //!< ki T [Nm/rad]
  double a_ = 0;              //!< derivative filter pole τ/(τ+T) [1]
  double b_ = 0;              //!< derivative filter gain kd/(τ+T) [Nm/rad]

  double i_ = 0;         //!< integral term [Nm]
  double d_ = 0;         //!< filtered derivative term [Nm]
  double e_prev_ = 0;    //!< previous error [rad]
  bool primed_ = false;  //!< e_prev_ holds a real previous error
  PidStatus status_ = PidStatus::kOk;
  PidTerms terms_{};
};

}  // namespace ilcan::control
