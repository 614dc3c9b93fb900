// Settings, hybrid gains (31) and learning filters (22, 26).
#include "ilcan/ilc/learning.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>

namespace ilcan::ilc {
namespace {

constexpr std::array<std::string_view, 4> kNames = {"RefILC(L)", "TrqILC(L)",
                                                    "RefILC(L)+TrqILC(L)", "RefILC(M)+TrqILC(M)"};

void require_norm(double v, const char* what) {
  if (!std::isfinite(v) || v < 0) {
    std::ostringstream m;
    m << "hybrid gains (31): " << what << " must be finite and >= 0, got " << v;
    throw std::invalid_argument(m.str());
  }
}

}  // namespace

std::string_view to_string(Setting s) noexcept { return kNames[static_cast<std::size_t>(s)]; }

Setting parse_setting(std::string_view name) {
  for (std::size_t i = 0; i < kNames.size(); ++i) {
    if (name == kNames[i]) return static_cast<Setting>(i);
  }
  std::ostringstream m;
  m << "unknown ILC setting '" << name << "'; expected one of";
  for (std::size_t i = 0; i < kNames.size(); ++i) m << (i ? ", " : " ") << '"' << kNames[i] << '"';
  throw std::invalid_argument(m.str());
}

bool learns_load_side(Setting s) noexcept { return s != Setting::kHybridMotor; }

bool uses_hybrid_gains(Setting s) noexcept {
  return s == Setting::kHybridLoad || s == Setting::kHybridMotor;
}

double gamma_u(double gamma_u_prev, double ep_norm2, double ep_norm2_prev) {
  if (!std::isfinite(gamma_u_prev) || gamma_u_prev <= 0) {
    std::ostringstream m;
    m << "hybrid gains (31a): previous gamma_u must be finite and > 0, got " << gamma_u_prev;
    throw std::invalid_argument(m.str());
  }
  require_norm(ep_norm2, "||e_p,k||_2");
  require_norm(ep_norm2_prev, "||e_p,k-1||_2");
  double change = 0;
  if (ep_norm2_prev > 0) {
    change = std::abs(ep_norm2 / ep_norm2_prev - 1.0);
  } else if (ep_norm2 > 0) {
    change = std::numeric_limits<double>::infinity();
  }
  return std::max(0.2, std::min(6.0 / gamma_u_prev * change, 1.0));
}

double gamma_r(double gamma_u_k, double e_inf, double e0_inf) {
  require_norm(gamma_u_k, "gamma_u,k");
  require_norm(e_inf, "||e_k||_inf");
  require_norm(e0_inf, "||e_0||_inf");
  double ratio = 0;
  if (e0_inf > 0) {
    ratio = std::min(2.0 * e_inf / e0_inf, 1.0);
  } else if (e_inf > 0) {
    ratio = 1.0;
  }
  return (1.0 - 0.8 * gamma_u_k) * ratio;
}

Gains fixed_gains(Setting s) {
  switch (s) {
    case Setting::kRefIlcLoad:
      return {1.0, 0.0};
    case Setting::kTrqIlcLoad:
      return {0.0, 1.0};
    default:
      throw std::invalid_argument("fixed_gains: setting " + std::string(to_string(s)) +
                                  " uses the iteration-varying gains of eq. (31)");
  }
}

Signal reference_increment(const model::ElasticJoint& j, bool load_side,
                           const ZeroPhaseLowPass& q, const Signal& e, double period_s) {
  const Signal qe = q.apply(e);
  if (!load_side) return qe;  // L_r = P̂_mu⁻¹ P̂_mu = 1
  return motor_from_load(j, qe, central_derivative(qe, period_s),
                         central_second_derivative(qe, period_s), period_s);
}

Signal torque_increment(const model::ElasticJoint& j, bool load_side, const ZeroPhaseLowPass& q,
                        const Signal& mu, const Signal& velocity, const Signal& accel,
                        double period_s) {
  const Signal qmu = q.apply(mu);
  if (load_side) {
    const Signal v = q.apply(velocity);
    const Signal a = q.apply(accel);
    const Signal jerk = central_derivative(a, period_s);
    const Signal snap = central_second_derivative(a, period_s);
    return qmu - torque_from_load_motion(j, v, a, jerk, snap, period_s);
  }
  const Signal v = q.apply(velocity);
  return qmu - torque_from_motor_motion(j, v, central_derivative(v, period_s), period_s);
}

Signal model_following_error(const model::ElasticJoint& j, bool load_side, const Signal& mu,
                             const Signal& measured, double period_s) {
  if (mu.size() != measured.size()) {
    std::ostringstream m;
    m << "model_following_error: mu has " << mu.size() << " samples, the measurement "
      << measured.size();
    throw std::invalid_argument(m.str());
  }
  const model::TransferFunction pu =
      load_side ? model::P_lu(j).times_s(2) : model::P_mu(j).times_s(1);
  return filter_from_rest_value(pu, mu, period_s) - measured;
}

}  // namespace ilcan::ilc
