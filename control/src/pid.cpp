#include "ilcan/control/pid.hpp"

#include <cmath>
#include <numbers>
#include <sstream>
#include <stdexcept>
#include <string>

namespace ilcan::control {
namespace {

void require(bool ok, const std::string& who, const char* what, const char* expected,
             double found) {
  if (ok) return;
  std::ostringstream m;
  m.precision(17);
  m << who << what << ": expected " << expected << ", found " << found;
  throw std::invalid_argument(m.str());
}

void check(const config::PidGains& g, double period_s, double output_limit_Nm,
           const std::string& who) {
  const auto nonneg = [](double v) { return std::isfinite(v) && v >= 0.0; };
  const auto pos = [](double v) { return std::isfinite(v) && v > 0.0; };
  require(pos(period_s), who, "period_s", "a finite period > 0 s", period_s);
  require(pos(output_limit_Nm), who, "output_limit_Nm", "a finite limit > 0 Nm", output_limit_Nm);
  require(nonneg(g.kp), who, "pid.kp", "a finite gain >= 0 Nm/rad", g.kp);
  require(nonneg(g.ki), who, "pid.ki", "a finite gain >= 0 Nm/(rad s)", g.ki);
  require(nonneg(g.kd), who, "pid.kd", "a finite gain >= 0 Nm s/rad", g.kd);
  require(pos(g.derivative_filter_hz), who, "pid.derivative_filter_hz", "a finite cut-off > 0 Hz",
          g.derivative_filter_hz);
  require(nonneg(g.integral_limit_Nm), who, "pid.integral_limit_Nm", "a finite limit >= 0 Nm",
          g.integral_limit_Nm);
}

}  // namespace

Pid::Pid(const config::PidGains& gains, double period_s, double output_limit_Nm)
    : gains_(gains), period_s_(period_s), u_max_(output_limit_Nm) {
  check(gains, period_s, output_limit_Nm, "Pid: ");
  const double tau = 1.0 / (2.0 * std::numbers::pi * gains.derivative_filter_hz);  // [s]
  i_max_ = gains.integral_limit_Nm;
  ki_T_ = gains.ki * period_s;
  a_ = tau / (tau + period_s);
  b_ = gains.kd / (tau + period_s);
}

Pid Pid::for_joint(const config::JointConfig& joint, double period_s) {
  check(joint.pid, period_s, joint.limits.torque_Nm, "Pid of joint '" + joint.name + "': ");
  return Pid(joint.pid, period_s, joint.limits.torque_Nm);
}

void Pid::reset() noexcept {
  i_ = 0;
  d_ = 0;
  e_prev_ = 0;
  primed_ = false;
  status_ = PidStatus::kOk;
  terms_ = PidTerms{};
}

double Pid::step(double reference_rad, double measured_rad, double feedforward_Nm,
                 double periods) noexcept {
  const double n = periods > 0.0 ? periods : 1.0;
  if (!std::isfinite(reference_rad) || !std::isfinite(measured_rad) ||
      !std::isfinite(feedforward_Nm)) {
    status_ = PidStatus::kNonFinite;
    terms_ = PidTerms{};
    return 0.0;
  }
  const double e = reference_rad - measured_rad;
  const double e_prev = primed_ ? e_prev_ : e;  // no derivative kick on the first step
  const double p = gains_.kp * e;
  const double d = a_ * d_ + b_ * (e - e_prev) / n;

  // Anti-windup rule 1: the integral clamp.
  double i = std::fmin(std::fmax(i_ + ki_T_ * n * e, -i_max_), i_max_);
  // Rule 2: conditional integration — drop an increment that pushes further into the clamp.
  const double u_try = p + i + d + feedforward_Nm;
  const bool held = (u_try > u_max_ && i > i_) || (u_try < -u_max_ && i < i_);
  if (held) i = i_;

  const double u = p + i + d + feedforward_Nm;
  const double out = std::fmin(std::fmax(u, -u_max_), u_max_);

  i_ = i;
  d_ = d;
  e_prev_ = e;
  primed_ = true;
  status_ = (u > u_max_ || u < -u_max_) ? PidStatus::kSaturated : PidStatus::kOk;
  terms_.error_rad = e;
  terms_.p_Nm = p;
  terms_.i_Nm = i;
  terms_.d_Nm = d;
  terms_.feedforward_Nm = feedforward_Nm;
  terms_.unclamped_Nm = u;
  terms_.output_Nm = out;
  terms_.integral_limited = ki_T_ > 0 && std::fabs(i) >= i_max_;
  terms_.integration_held = held;
  return out;
}

}  // namespace ilcan::control
