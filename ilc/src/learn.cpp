// The learn step: errors, gains (31), updates (29–30, literal or on the increment), tables,
// state, report, guard.
#include "ilcan/ilc/learn.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <utility>

namespace ilcan::ilc {
namespace {

using model::kJoints;

void check_series(const JointSeries& s, Eigen::Index samples, const char* name) {
  if (s.cols() != samples) {
    std::ostringstream m;
    m << "learn_step: measured " << name << " has " << s.cols() << " samples, expected "
      << samples;
    throw std::invalid_argument(m.str());
  }
  for (Eigen::Index c = 0; c < samples; ++c) {
    for (int i = 0; i < kJoints; ++i) {
      if (!std::isfinite(s(i, c))) {
        std::ostringstream m;
        m << "learn_step: measured " << name << " of joint " << i + 1 << " at sample " << c
          << " is not finite";
        throw std::invalid_argument(m.str());
      }
    }
  }
}

double rms(const Signal& x) {
  return x.size() ? std::sqrt(x.squaredNorm() / static_cast<double>(x.size())) : 0.0;
}

//! Samples at the start and at the end of the trajectory in which every joint is at rest
//! (|q̇_ld|, |q̈_ld| ≤ 1e-9).
std::pair<Eigen::Index, Eigen::Index> rest_samples(const model::JointTrajectory& traj) {
  const Eigen::Index n = traj.q().cols();
  auto at_rest = [&](Eigen::Index c) {
    return traj.qd().col(c).cwiseAbs().maxCoeff() <= 1e-9 &&
           traj.qdd().col(c).cwiseAbs().maxCoeff() <= 1e-9;
  };
  Eigen::Index lead = 0;
  while (lead < n && at_rest(lead)) ++lead;
  Eigen::Index trail = 0;
  while (trail < n - lead && at_rest(n - 1 - trail)) ++trail;
  return {lead, trail};
}

//! C² smooth step 0 → 1 on [0, 1].
double smooth_step(double x) {
  if (x <= 0) return 0;
  if (x >= 1) return 1;
  return x * x * x * (10.0 + x * (-15.0 + 6.0 * x));
}

//! The edge window of the updates (file comment of learn.hpp): 0 at the first and the last
//! sample, rising C²-smoothly to 1 over the first half of the leading rest and falling over the
//! last half of the trailing rest (at least 2 samples each).
Signal edge_window(Eigen::Index n, Eigen::Index lead, Eigen::Index trail) {
  const double lt = std::max(2.0, 0.5 * static_cast<double>(lead));
  const double tt = std::max(2.0, 0.5 * static_cast<double>(trail));
  Signal w(n);
  for (Eigen::Index c = 0; c < n; ++c) {
    w(c) = smooth_step(static_cast<double>(c) / lt) *
           smooth_step(static_cast<double>(n - 1 - c) / tt);
  }
  return w;
}

}  // namespace

std::string_view to_string(UpdateForm f) noexcept {
  return f == UpdateForm::kLiteral ? "literal" : "increment";
}

std::string_view to_string(GainNorm g) noexcept {
  return g == GainNorm::kLiteral ? "literal" : "filtered";
}

UpdateForm parse_update_form(std::string_view name) {
  if (name == "increment") return UpdateForm::kIncrement;
  if (name == "literal") return UpdateForm::kLiteral;
  throw std::invalid_argument("unknown update form '" + std::string(name) +
                              "'; expected \"increment\" (x_0 + Q(x_k - x_0) + gamma L Q e) or "
                              "\"literal\" (eq. 29-30: Q x_k + gamma L Q e)");
}

GainNorm parse_gain_norm(std::string_view name) {
  if (name == "filtered") return GainNorm::kFiltered;
  if (name == "literal") return GainNorm::kLiteral;
  throw std::invalid_argument("unknown gain norm '" + std::string(name) +
                              "'; expected \"filtered\" (eq. 31 on Q e_p) or \"literal\" "
                              "(eq. 31 on e_p as written)");
}

std::array<ZeroPhaseLowPass, kJoints> q_filters(const NominalJoints& joints,
                                                const LearnOptions& options, double period_s) {
  auto make = [&](std::size_t i) {
    double fc = options.q_cutoff_hz[i];
    if (fc == 0)
      fc = kDefaultQCutoffScale[i] * model::anti_resonance(model::P_mu(joints[i])).frequency_hz;
    try {
      return ZeroPhaseLowPass(fc, period_s,
                              options.q_orders[i] != 0 ? options.q_orders[i] : options.q_order);
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument("Q filter of joint " + std::to_string(i + 1) + ": " + e.what());
    }
  };
  return {make(0), make(1), make(2), make(3), make(4), make(5)};
}

LearnResult learn_step(const config::RobotConfig& cfg, const model::RobotModel& robot,
                       const model::JointTrajectory& traj, const control::Tables& tables_k,
                       const LearnState& state, Setting setting, const Measurements& measured,
                       const LearnOptions& options, const LearnBase* base) {
  if (setting != state.setting) {
    throw std::invalid_argument("learn_step: setting " + std::string(to_string(setting)) +
                                " differs from the learn state's " +
                                std::string(to_string(state.setting)));
  }
  if (tables_k.header.iteration != state.iteration) {
    std::ostringstream m;
    m << "learn_step: tables are of iteration " << tables_k.header.iteration
      << ", the learn state expects run " << state.iteration;
    throw std::invalid_argument(m.str());
  }
  if (state.iteration == std::numeric_limits<std::uint32_t>::max()) {
    throw std::invalid_argument("learn_step: run " + std::to_string(state.iteration) +
                                " is the last iteration a tables file can count (2^32 - 1)");
  }
  const Eigen::Index n = traj.q().cols();
  if (tables_k.header.samples != static_cast<std::size_t>(n)) {
    std::ostringstream m;
    m << "learn_step: tables have " << tables_k.header.samples << " samples, the trajectory '"
      << traj.name << "' " << n;
    throw std::invalid_argument(m.str());
  }
  if (!(options.divergence_factor > 1.0) || !std::isfinite(options.divergence_factor)) {
    std::ostringstream m;
    m << "learn_step: divergence_factor must be finite and > 1, got " << options.divergence_factor;
    throw std::invalid_argument(m.str());
  }
  check_series(measured.q_l, n, "q_l");
  check_series(measured.qd_l, n, "qd_l");
  check_series(measured.qdd_l, n, "qdd_l");
  check_series(measured.q_m, n, "q_m");
  check_series(measured.qd_m, n, "qd_m");
  check_series(measured.tau_cmd_Nm, n, "tau_cmd_Nm");
  const bool have_std = measured.q_l_std.size() > 0;
  if (have_std) check_series(measured.q_l_std, n, "q_l_std");
  if (options.trust && learns_load_side(setting) && !have_std)
    throw std::invalid_argument("learn_step: trust needs the estimator's q_l_std");

  const double T = traj.period_s;
  const NominalJoints joints = model::elastic_joints(cfg);
  const MotorFeedforward ff = motor_feedforward(joints, traj);
  const std::array<ZeroPhaseLowPass, kJoints> q = q_filters(joints, options, T);
  const JointSeries r_k = series_from_column(tables_k.r_q_rad, static_cast<std::size_t>(n));
  const JointSeries tau_k = series_from_column(tables_k.tau_nl_Nm, static_cast<std::size_t>(n));
  const bool load = learns_load_side(setting);
  const std::uint32_t k = state.iteration;
  const auto [lead, trail] = rest_samples(traj);
  const Signal window = edge_window(n, lead, trail);
  // x_0 of the increment form: the model-based initial updates (eq. 9–10), the very values
  // initial_tables() puts into the iteration-0 tables.
  const bool increment = options.update == UpdateForm::kIncrement;
  LearnBase x0;
  if (increment && base != nullptr) {
    for (const JointSeries* b : {&base->r_q, &base->tau_nl}) {
      if (b->rows() != kJoints || b->cols() != n) {
        std::ostringstream m;
        m << "learn_step: the base x_0 is " << b->rows() << " x " << b->cols() << ", expected "
          << kJoints << " x " << n;
        throw std::invalid_argument(m.str());
      }
    }
    x0 = *base;
  } else if (increment) {
    InitialUpdates u = initial_updates(cfg, robot, traj);
    x0 = {std::move(u.r_q), std::move(u.tau_nl)};
  }

  LearnResult out{JointSeries(kJoints, n), JointSeries(kJoints, n), {}, state, {}};
  out.report.iteration = k;
  out.report.setting = setting;
  std::ostringstream diverged;
  for (std::size_t i = 0; i < static_cast<std::size_t>(kJoints); ++i) {
    const auto r = static_cast<Eigen::Index>(i);
    const model::ElasticJoint& j = joints[i];
    const Signal e_load = (traj.q().row(r) - measured.q_l.row(r)).transpose();
    const Signal e_motor = (ff.q_md.row(r) - measured.q_m.row(r)).transpose();
    const Signal& e = load ? e_load : e_motor;
    const Signal mu = (measured.tau_cmd_Nm.row(r) - tau_k.row(r)).transpose();
    const Signal velocity = load ? Signal(measured.qd_l.row(r).transpose())
                                 : Signal(measured.qd_m.row(r).transpose());
    const Signal accel = measured.qdd_l.row(r).transpose();
    const Signal e_p = model_following_error(j, load, mu, load ? accel : velocity, T);

    JointReport& jr = out.report.joints[i];
    jr.rms_load_rad = rms(e_load);
    jr.max_load_rad = e_load.cwiseAbs().maxCoeff();
    jr.rms_motor_rad = rms(e_motor);
    jr.max_motor_rad = e_motor.cwiseAbs().maxCoeff();
    const Signal e_p_filtered = q[i].apply(e_p);
    jr.ep_norm2 = options.gain_norm == GainNorm::kFiltered ? e_p_filtered.norm() : e_p.norm();
    jr.ep_rms = rms(e_p);
    jr.ep_filtered_rms = rms(e_p_filtered);
    jr.q_cutoff_hz = q[i].cutoff_hz();
    jr.q_order = q[i].order();
    const double e_rms = load ? jr.rms_load_rad : jr.rms_motor_rad;
    const double e_inf = load ? jr.max_load_rad : jr.max_motor_rad;

    const JointLearnState& prev = state.joints[i];
    if (!uses_hybrid_gains(setting)) {
      jr.gains = fixed_gains(setting);
    } else if (k == 0) {
      jr.gains = kInitialGains;
    } else {
      jr.gains.gamma_u = gamma_u(prev.gamma_u, jr.ep_norm2, prev.ep_norm2);
      jr.gains.gamma_r = gamma_r(jr.gains.gamma_u, e_inf, prev.e0_inf);
    }
    const Gains schedule = jr.gains;  // eq. (31)'s own history, without the trust
    if (have_std) jr.estimate_std_rad = rms(Signal(measured.q_l_std.row(r).transpose()));
    if (options.trust && load) {
      const double e2 = jr.rms_load_rad * jr.rms_load_rad;
      const double s2 = jr.estimate_std_rad * jr.estimate_std_rad;
      jr.trust = e2 + s2 > 0 ? e2 / (e2 + s2) : 1.0;
      jr.gains.gamma_r *= jr.trust;
      jr.gains.gamma_u *= jr.trust;
    }
    if (options.divergence_guard && k > 0 && std::isfinite(prev.best_rms) &&
        e_rms > options.divergence_factor * prev.best_rms) {
      diverged << "\n  joint " << cfg.joints[i].name << ": RMS " << (load ? "load" : "motor")
               << "-side error " << e_rms << " rad in run " << k << " > "
               << options.divergence_factor << " × the best " << prev.best_rms
               << " rad (run " << prev.best_iteration << ")";
    }

    // Eq. (29) and (30), literally or on the increment x_k − x_0 (file comment), the change
    // from run k windowed at the rest edges.
    const Signal tau_now = tau_k.row(r).transpose();
    const Signal r_now = r_k.row(r).transpose();
    auto filtered = [&](const Signal& now, const JointSeries& x0_all) -> Signal {
      if (!increment) return q[i].apply(now);
      const Signal b = x0_all.row(r).transpose();
      return b + q[i].apply(now - b);
    };
    const Signal tau_next =
        filtered(tau_now, x0.tau_nl) +
        jr.gains.gamma_u * torque_increment(j, load, q[i], mu, velocity, accel, T);
    const Signal r_next =
        filtered(r_now, x0.r_q) + jr.gains.gamma_r * reference_increment(j, load, q[i], e, T);
    out.tau_nl.row(r) = (tau_now + window.cwiseProduct(tau_next - tau_now)).transpose();
    out.r_q.row(r) = (r_now + window.cwiseProduct(r_next - r_now)).transpose();

    JointLearnState& next = out.state.joints[i];
    next.gamma_u = schedule.gamma_u > 0 ? schedule.gamma_u : prev.gamma_u;
    next.gamma_r = schedule.gamma_r;
    next.ep_norm2 = jr.ep_norm2;
    if (k == 0) next.e0_inf = e_inf;
    if (!(e_rms >= prev.best_rms)) {
      next.best_rms = e_rms;
      next.best_iteration = k;
    }
  }
  if (!diverged.str().empty()) {
    throw DivergenceError("learn_step refused run " + std::to_string(k) + " (" +
                          std::string(to_string(setting)) + "): the tracking error grew" +
                          diverged.str() +
                          "\nnothing was learned; rerun the best tables, lower the Q cut-off, or "
                          "switch the guard off");
  }
  out.state.iteration = k + 1;
  out.tables = make_tables(cfg, joints, traj, out.r_q, out.tau_nl, k + 1,
                           options.clamp_feedforward ? &out.clamped_samples : nullptr);
  // T_k+1 carries the state it continues from: one file, one rename (tables.hpp).
  out.tables.header.learn_state = format_learn_state_line(out.state);
  if (options.clamp_feedforward) out.tau_nl = series_from_column(out.tables.tau_nl_Nm, out.tables.header.samples);
  out.report.convergence = check_convergence(
      cfg, joints, q, load, load_inertia_range(robot, traj, options.inertia_stride));
  return out;
}

}  // namespace ilcan::ilc
