// The automatic Q choice (q_choice.hpp).
#include "ilcan/ilc/q_choice.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>
#include <stdexcept>

#include "ilcan/ilc/q_filter.hpp"

namespace ilcan::ilc {
namespace {

void require_bound(double v, const char* what) {
  if (!std::isfinite(v) || v < 0 || v > 0.9) {
    std::ostringstream m;
    m << "choose_q: relative uncertainty of " << what << " must be in [0, 0.9], got " << v;
    throw std::invalid_argument(m.str());
  }
}

//! The envelope over the uncertainty set of the unfiltered rate terms.
struct Envelope {
  std::vector<double> f_hz, reference, torque;
};

Envelope envelope(const model::ElasticJoint& nom, const config::PidGains& pid, double T,
                  bool load_side, double m_lo, double m_hi, const ModelUncertainty& u) {
  Envelope e;
  bool first = true;
  for (double m : {m_lo, nom.load_inertia, m_hi}) {
    for (double k : {1.0 - u.stiffness, 1.0, 1.0 + u.stiffness}) {
      for (double mm : {1.0 - u.motor_inertia, 1.0, 1.0 + u.motor_inertia}) {
        model::ElasticJoint act = nom;
        act.load_inertia = m;
        act.stiffness *= k;
        act.motor_inertia *= mm;
        const RateSpectrum s = rate_spectrum(nom, act, pid, T, load_side);
        if (first) {
          e.f_hz = s.f_hz;
          e.reference = s.reference;
          e.torque = s.torque;
          first = false;
          continue;
        }
        for (std::size_t i = 0; i < s.f_hz.size(); ++i) {
          e.reference[i] = std::max(e.reference[i], s.reference[i]);
          e.torque[i] = std::max(e.torque[i], s.torque[i]);
        }
      }
    }
  }
  return e;
}

}  // namespace

std::array<QChoice, model::kJoints> choose_q(
    const config::RobotConfig& cfg, const std::array<model::ElasticJoint, model::kJoints>& joints,
    bool load_side, const InertiaRange& range, double period_s, const ModelUncertainty& u,
    const std::vector<int>& orders) {
  for (int o : orders)
    if (o != 2 && o != 4)
      throw std::invalid_argument("choose_q: Q order " + std::to_string(o) + ", expected 2 or 4");
  if (orders.empty()) throw std::invalid_argument("choose_q: no Q order to try");
  std::vector<int> tried = orders;  // ascending: at one cut-off the higher order wins
  std::sort(tried.begin(), tried.end());
  require_bound(u.stiffness, "K_J");
  require_bound(u.motor_inertia, "M_m");
  require_bound(u.load_inertia, "M_n");
  if (cfg.joints.size() != static_cast<std::size_t>(model::kJoints)) {
    std::ostringstream m;
    m << "choose_q: configuration has " << cfg.joints.size() << " joints, expected "
      << model::kJoints;
    throw std::invalid_argument(m.str());
  }
  std::array<QChoice, model::kJoints> out{};
  for (std::size_t i = 0; i < joints.size(); ++i) {
    const model::ElasticJoint& nom = joints[i];
    const double lo = std::isfinite(range.min[i]) && range.min[i] > 0
                          ? std::min(range.min[i], nom.load_inertia)
                          : nom.load_inertia;
    const double hi = std::isfinite(range.max[i]) && range.max[i] > 0
                          ? std::max(range.max[i], nom.load_inertia)
                          : nom.load_inertia;
    const Envelope env = envelope(nom, cfg.joints[i].pid, period_s, load_side,
                                  lo * (1.0 - u.load_inertia), hi * (1.0 + u.load_inertia), u);
    const double f_ar = nom.anti_resonance_hz();
    auto rates = [&](const ZeroPhaseLowPass& q) {
      double br = 0, bu = 0;
      for (std::size_t k = 0; k < env.f_hz.size(); ++k) {
        const double qf = q.response(env.f_hz[k]);
        br = std::max(br, qf * env.reference[k]);
        bu = std::max(bu, qf * env.torque[k]);
      }
      return std::pair{br, bu};
    };
    QChoice best;
    bool found = false;
    for (double scale : kQScaleGrid) {
      for (int order : tried) {
        const double fc = scale * f_ar;
        if (!(fc < 0.45 / period_s)) continue;
        const ZeroPhaseLowPass q(fc, period_s, order);
        const auto [br, bu] = rates(q);
        if (br < kQBetaMargin && bu < kQBetaMargin) {
          best = {fc, scale, order, br, bu, true};  // ascending: the last feasible is the largest
          found = true;
        }
      }
    }
    if (!found) {
      const double fc = kQScaleGrid.front() * f_ar;
      const int order = tried.front();
      const auto [br, bu] = rates(ZeroPhaseLowPass(fc, period_s, order));
      best = {fc, kQScaleGrid.front(), order, br, bu, false};
    }
    out[i] = best;
  }
  return out;
}

std::string describe(const std::array<QChoice, model::kJoints>& choice,
                     const config::RobotConfig& cfg) {
  std::string s;
  char buf[200];
  for (std::size_t i = 0; i < choice.size(); ++i) {
    const QChoice& c = choice[i];
    std::snprintf(buf, sizeof buf,
                  "%s: Q %.2f Hz (%.2f x %.2f Hz) order %d, beta_r %.2f, beta_u %.2f%s\n",
                  i < cfg.joints.size() ? cfg.joints[i].name.c_str() : "?", c.cutoff_hz, c.scale,
                  c.scale > 0 ? c.cutoff_hz / c.scale : 0.0, c.order, c.beta_r, c.beta_u,
                  c.feasible ? "" : "  (no candidate has beta < 0.9: the smallest cut-off is taken)");
    s += buf;
  }
  return s;
}

}  // namespace ilcan::ilc
