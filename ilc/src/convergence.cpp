// β_r (23), β_u (27) and S_p from frequency responses.
#include "ilcan/ilc/convergence.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <sstream>
#include <stdexcept>

#include "ilcan/model/dynamics.hpp"

namespace ilcan::ilc {
namespace {

using Complex = std::complex<double>;
constexpr double kPi = std::numbers::pi;
constexpr int kGridPoints = 3000;  // log grid points, 0.01 Hz … 0.99·Nyquist

void keep_max(Peak& p, double value, double f) {
  if (value > p.value) p = {value, f};
}

}  // namespace

Complex pid_response(const config::PidGains& g, double period_s, double f_hz) noexcept {
  const Complex zi = std::polar(1.0, -2.0 * kPi * f_hz * period_s);
  const double tau = 1.0 / (2.0 * kPi * g.derivative_filter_hz);
  const double ki = g.integral_limit_Nm > 0 ? g.ki : 0.0;  // pid.hpp: limit 0 disables i
  return g.kp + ki * period_s / (1.0 - zi) +
         g.kd * (1.0 - zi) / ((tau + period_s) - tau * zi);
}

RateSpectrum rate_spectrum(const model::ElasticJoint& nominal, const model::ElasticJoint& actual,
                           const config::PidGains& pid, double T, bool load_side) {
  const model::DecoupledJoint nom = model::decoupled_model(nominal);
  const model::DiscreteDecoupledJoint nom_d = model::discretize(nom, T);
  const model::DiscreteDecoupledJoint act_d = model::discretize(model::decoupled_model(actual), T);
  RateSpectrum r;
  for (auto* v : {&r.f_hz, &r.reference, &r.torque, &r.sensitivity}) v->resize(kGridPoints);
  const double f_lo = 0.01;
  const double f_hi = 0.99 * 0.5 / T;
  for (int k = 0; k < kGridPoints; ++k) {
    const double f = f_lo * std::pow(f_hi / f_lo, static_cast<double>(k) / (kGridPoints - 1));
    const Complex c = pid_response(pid, T, f);
    const Complex s_p = 1.0 / (1.0 + c * act_d.P_mu.frequency_response(f));
    const Complex s_p_nom = 1.0 / (1.0 + c * nom_d.P_mu.frequency_response(f));
    const Complex pu = load_side ? act_d.P_lu.frequency_response(f)
                                 : act_d.P_mu.frequency_response(f);
    const Complex pu_nom = load_side ? nom.P_lu.frequency_response(f)
                                     : nom.P_mu.frequency_response(f);
    const Complex ratio = pu / pu_nom;  // P̂_u⁻¹ P_u
    const auto u = static_cast<std::size_t>(k);
    r.f_hz[u] = f;
    r.reference[u] = std::abs(1.0 - ratio * s_p / s_p_nom);
    r.torque[u] = std::abs((1.0 - ratio) * s_p);
    r.sensitivity[u] = std::abs(s_p);
  }
  return r;
}

Rates convergence_rates(const model::ElasticJoint& nominal, const model::ElasticJoint& actual,
                        const config::PidGains& pid, const ZeroPhaseLowPass& q, bool load_side) {
  const RateSpectrum sp = rate_spectrum(nominal, actual, pid, q.period_s(), load_side);
  Rates r;
  for (std::size_t k = 0; k < sp.f_hz.size(); ++k) {
    const double f = sp.f_hz[k];
    const double qf = q.response(f);
    keep_max(r.beta_r, qf * sp.reference[k], f);
    keep_max(r.beta_u, qf * sp.torque[k], f);
    keep_max(r.sensitivity, sp.sensitivity[k], f);
  }
  return r;
}

InertiaRange load_inertia_range(const model::RobotModel& robot, const model::JointTrajectory& traj,
                                std::size_t stride) {
  if (stride == 0) throw std::invalid_argument("load_inertia_range: stride must be >= 1");
  const auto n = static_cast<std::size_t>(traj.q().cols());
  if (n == 0) throw std::invalid_argument("load_inertia_range: empty trajectory " + traj.name);
  InertiaRange r;
  r.min.fill(std::numeric_limits<double>::infinity());
  r.max.fill(-std::numeric_limits<double>::infinity());
  model::ModelWorkspace ws(robot);
  auto visit = [&](std::size_t c) {
    const model::JointMatrix m =
        model::mass_matrix(robot, ws, traj.q().col(static_cast<Eigen::Index>(c)));
    for (int i = 0; i < model::kJoints; ++i) {
      r.min[static_cast<std::size_t>(i)] = std::min(r.min[static_cast<std::size_t>(i)], m(i, i));
      r.max[static_cast<std::size_t>(i)] = std::max(r.max[static_cast<std::size_t>(i)], m(i, i));
    }
  };
  for (std::size_t c = 0; c < n; c += stride) visit(c);
  visit(n - 1);
  return r;
}

ConvergenceReport check_convergence(const config::RobotConfig& cfg,
                                    const std::array<model::ElasticJoint, model::kJoints>& joints,
                                    const std::array<ZeroPhaseLowPass, model::kJoints>& q,
                                    bool load_side, const InertiaRange& range) {
  if (cfg.joints.size() != static_cast<std::size_t>(model::kJoints)) {
    std::ostringstream m;
    m << "check_convergence: configuration has " << cfg.joints.size() << " joints, expected "
      << model::kJoints;
    throw std::invalid_argument(m.str());
  }
  ConvergenceReport rep;
  for (std::size_t i = 0; i < joints.size(); ++i) {
    const model::ElasticJoint& nom = joints[i];
    const config::PidGains& pid = cfg.joints[i].pid;
    JointConvergence& jc = rep.joints[i];
    jc.nominal = convergence_rates(nom, nom, pid, q[i], load_side);
    jc.worst = jc.nominal;
    jc.worst_beta_r_inertia = jc.worst_beta_u_inertia = nom.load_inertia;
    const double mn = nom.load_inertia;
    for (double m : {range.min[i], 0.5 * (range.min[i] + mn), mn, 0.5 * (mn + range.max[i]),
                     range.max[i]}) {
      if (!std::isfinite(m) || m <= 0) continue;
      model::ElasticJoint act = nom;
      act.load_inertia = m;
      const Rates r = convergence_rates(nom, act, pid, q[i], load_side);
      if (r.beta_r.value > jc.worst.beta_r.value) {
        jc.worst.beta_r = r.beta_r;
        jc.worst_beta_r_inertia = m;
      }
      if (r.beta_u.value > jc.worst.beta_u.value) {
        jc.worst.beta_u = r.beta_u;
        jc.worst_beta_u_inertia = m;
      }
      if (r.sensitivity.value > jc.worst.sensitivity.value) jc.worst.sensitivity = r.sensitivity;
    }
    auto warn = [&](const char* what, const Peak& p, double inertia) {
      if (p.value < 1.0) return;
      std::ostringstream m;
      m << "joint " << cfg.joints[i].name << ": " << what << " = " << p.value << " >= 1 at "
        << p.frequency_hz << " Hz (load inertia " << inertia << " kg m^2, Q cut-off "
        << q[i].cutoff_hz() << " Hz): monotonic convergence is not guaranteed";
      rep.warnings.push_back(m.str());
    };
    warn("beta_r (eq. 23)", jc.worst.beta_r, jc.worst_beta_r_inertia);
    warn("beta_u (eq. 27)", jc.worst.beta_u, jc.worst_beta_u_inertia);
  }
  return rep;
}

}  // namespace ilcan::ilc
