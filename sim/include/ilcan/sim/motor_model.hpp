// The motor behind an emulated drive: a pluggable interface (the elastic-joint plant will
// implement it later) and a trivial first-order motor.
#pragma once

namespace ilcan::sim {

//! What the drive emulator needs from the physics: apply a torque over a step, read the shaft.
class MotorModel {
 public:
  virtual ~MotorModel() = default;
  MotorModel() = default;
  MotorModel(const MotorModel&) = delete;
  MotorModel& operator=(const MotorModel&) = delete;

  //! Applies tau_Nm [Nm] at the motor shaft for dt_s [s] (held constant) and advances the state.
  virtual void apply_torque(double tau_Nm, double dt_s) noexcept = 0;
  //! Motor shaft angle [rad].
  [[nodiscard]] virtual double position_rad() const noexcept = 0;
  //! Motor shaft speed [rad/s].
  [[nodiscard]] virtual double velocity_rad_s() const noexcept = 0;
};

//! A rigid rotor with viscous damping: J·dω/dt = τ − b·ω, dq/dt = ω.
//! apply_torque integrates it exactly for a constant τ (any dt, no stability limit):
//!   ω(dt) = ω∞ + (ω0 − ω∞)·e^(−dt/T),  q(dt) = q0 + ω∞·dt + (ω0 − ω∞)·T·(1 − e^(−dt/T)),
//! with T = J/b and ω∞ = τ/b (b = 0: constant acceleration τ/J).
class FirstOrderMotor final : public MotorModel {
 public:
  //! Parameters and initial state.
  struct Params {
    double inertia_kg_m2 = 1.0e-4;  //!< rotor inertia J [kg m^2], > 0
    double damping_Nm_s = 1.0e-3;   //!< viscous damping b [Nm s/rad], >= 0
    double position_rad = 0.0;      //!< initial angle q0 [rad]
    double velocity_rad_s = 0.0;    //!< initial speed ω0 [rad/s]
  };

  //! @throws std::invalid_argument for J <= 0, b < 0 or a value that is not finite.
  explicit FirstOrderMotor(const Params& p);
  FirstOrderMotor() : FirstOrderMotor(Params{}) {}

  void apply_torque(double tau_Nm, double dt_s) noexcept override;
  [[nodiscard]] double position_rad() const noexcept override { return q_; }
  [[nodiscard]] double velocity_rad_s() const noexcept override { return w_; }

  //! Puts the rotor at q [rad] with speed w [rad/s].
  void set_state(double q_rad, double w_rad_s) noexcept {
    q_ = q_rad;
    w_ = w_rad_s;
  }
  [[nodiscard]] const Params& params() const noexcept { return p_; }

 private:
  Params p_;
  double q_;  //!< angle [rad]
  double w_;  //!< speed [rad/s]
};

}  // namespace ilcan::sim
