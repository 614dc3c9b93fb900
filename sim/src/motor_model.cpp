#include "ilcan/sim/motor_model.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

namespace ilcan::sim {

FirstOrderMotor::FirstOrderMotor(const Params& p)
    : p_(p), q_(p.position_rad), w_(p.velocity_rad_s) {
  const auto bad = [](const std::string& what) {
    throw std::invalid_argument("FirstOrderMotor: " + what);
  };
  if (!std::isfinite(p.inertia_kg_m2) || p.inertia_kg_m2 <= 0.0)
    bad("expected inertia_kg_m2 > 0, found " + std::to_string(p.inertia_kg_m2));
  if (!std::isfinite(p.damping_Nm_s) || p.damping_Nm_s < 0.0)
    bad("expected damping_Nm_s >= 0, found " + std::to_string(p.damping_Nm_s));
  if (!std::isfinite(p.position_rad) || !std::isfinite(p.velocity_rad_s))
    bad("expected a finite initial position and velocity");
}

void FirstOrderMotor::apply_torque(double tau_Nm, double dt_s) noexcept {
  if (!(dt_s > 0.0) || !std::isfinite(tau_Nm)) return;
  const double J = p_.inertia_kg_m2;
  const double b = p_.damping_Nm_s;
  if (b <= 0.0) {
    const double a = tau_Nm / J;  // [rad/s^2]
    q_ += w_ * dt_s + 0.5 * a * dt_s * dt_s;
    w_ += a * dt_s;
    return;
  }
  const double T = J / b;                       // time constant [s]
  const double w_inf = tau_Nm / b;              // steady-state speed [rad/s]
  const double decay = -std::expm1(-dt_s / T);  // 1 − e^(−dt/T), accurate for small dt
  q_ += w_inf * dt_s + (w_ - w_inf) * T * decay;
  w_ = w_inf + (w_ - w_inf) * (1.0 - decay);
}

}  // namespace ilcan::sim
