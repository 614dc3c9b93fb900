// F1/F2 (eq. 7–8), the initial updates (eq. 9–13) and the tables made from learned updates.
#include "ilcan/ilc/feedforward.hpp"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <sstream>
#include <stdexcept>
#include <vector>

#include "ilcan/ilc/q_filter.hpp"
#include "ilcan/model/dynamics.hpp"

namespace ilcan::ilc {
namespace {

using model::ElasticJoint;
using model::kJoints;
using model::TransferFunction;

void require_same_size(const Signal& a, const Signal& b, const char* what) {
  if (a.size() != b.size()) {
    std::ostringstream m;
    m << what << ": signals must have the same length, got " << a.size() << " and " << b.size();
    throw std::invalid_argument(m.str());
  }
}

//! 1/k = 1/(D_J s + K_J) [rad/Nm].
TransferFunction inverse_k(const ElasticJoint& j) {
  if (j.joint_damping == 0) return TransferFunction({1.0}, {j.stiffness});
  return TransferFunction({1.0}, {j.joint_damping, j.stiffness});
}

//! b = M_n s² + (D_J + D_l) s + K_J.
model::Polynomial b_poly(const ElasticJoint& j) {
  return {j.load_inertia, j.joint_damping + j.load_damping, j.stiffness};
}

void check_period(const config::RobotConfig& cfg, double period_s) {
  const double configured = static_cast<double>(cfg.control_period_us) * 1e-6;
  if (!(std::abs(period_s - configured) <= 1e-9)) {
    std::ostringstream m;
    m << "trajectory sample period " << period_s << " s differs from the configured control "
      << "period " << configured << " s (" << cfg.source << ")";
    throw std::invalid_argument(m.str());
  }
  if (cfg.joints.size() != static_cast<std::size_t>(kJoints)) {
    std::ostringstream m;
    m << "configuration " << cfg.source << " has " << cfg.joints.size() << " joints, expected "
      << kJoints;
    throw std::invalid_argument(m.str());
  }
}

void check_trajectory(const model::JointTrajectory& traj) {
  if (!std::isfinite(traj.period_s) || traj.period_s <= 0) {
    std::ostringstream m;
    m << "trajectory '" << traj.name << "': sample period must be > 0 s, got " << traj.period_s;
    throw std::invalid_argument(m.str());
  }
  const Eigen::Index n = traj.derivative[0].cols();
  if (n == 0) throw std::invalid_argument("trajectory '" + traj.name + "' has no samples");
  for (std::size_t d = 0; d < traj.derivative.size(); ++d) {
    const JointSeries& s = traj.derivative[d];
    if (s.cols() != n) {
      std::ostringstream m;
      m << "trajectory '" << traj.name << "': derivative " << d << " has " << s.cols()
        << " samples, expected " << n << " (as the position)";
      throw std::invalid_argument(m.str());
    }
    for (Eigen::Index c = 0; c < n; ++c) {
      for (int i = 0; i < kJoints; ++i) {
        if (!std::isfinite(s(i, c))) {
          std::ostringstream m;
          m << "trajectory '" << traj.name << "': derivative " << d << " of joint " << i + 1
            << " at sample " << c << " is not finite";
          throw std::invalid_argument(m.str());
        }
      }
    }
  }
}

}  // namespace

Signal filter_from_rest_value(const TransferFunction& g, const Signal& u, double period_s) {
  if (u.size() == 0) return {};
  const model::DiscreteTransferFunction h =
      model::discretize(g, period_s, model::Discretization::kTustin);
  const double dc = h.dc_gain();
  if (!std::isfinite(dc)) {
    throw std::invalid_argument(
        "filter_from_rest_value: the filter has a pole at z = 1, no steady state to start in");
  }
  const double u0 = u(0);
  std::vector<double> v(static_cast<std::size_t>(u.size()));
  for (Eigen::Index i = 0; i < u.size(); ++i) v[static_cast<std::size_t>(i)] = u(i) - u0;
  const std::vector<double> y = h.filter(v);
  Signal out(u.size());
  for (Eigen::Index i = 0; i < u.size(); ++i) out(i) = y[static_cast<std::size_t>(i)] + dc * u0;
  return out;
}

Signal motor_from_load(const ElasticJoint& j, const Signal& x, const Signal& xd, const Signal& xdd,
                       double period_s) {
  require_same_size(x, xd, "motor_from_load");
  require_same_size(x, xdd, "motor_from_load");
  const Signal w = j.load_inertia * xdd + j.load_damping * xd;  // drives the deflection [Nm]
  return j.gear_ratio * (x + filter_from_rest_value(inverse_k(j), w, period_s));
}

Signal torque_from_load_motion(const ElasticJoint& j, const Signal& xd, const Signal& xdd,
                               const Signal& xddd, const Signal& xdddd, double period_s) {
  require_same_size(xd, xdd, "torque_from_load_motion");
  require_same_size(xd, xddd, "torque_from_load_motion");
  require_same_size(xd, xdddd, "torque_from_load_motion");
  const Signal qd_m = motor_from_load(j, xd, xdd, xddd, period_s);
  const Signal qdd_m = motor_from_load(j, xdd, xddd, xdddd, period_s);
  return j.motor_inertia * qdd_m + j.motor_damping * qd_m +
         (j.load_inertia * xdd + j.load_damping * xd) / j.gear_ratio;
}

Signal torque_from_motor_motion(const ElasticJoint& j, const Signal& xd, const Signal& xdd,
                                double period_s) {
  require_same_size(xd, xdd, "torque_from_motor_motion");
  const double N = j.gear_ratio;
  const Signal w = (j.load_inertia * xdd + j.load_damping * xd) / N;
  const TransferFunction inv_b({1.0}, b_poly(j));
  const TransferFunction s_over_b({1.0, 0.0}, b_poly(j));
  const Signal delta = filter_from_rest_value(inv_b, w, period_s);     // x/N − q_l [rad]
  const Signal delta_d = filter_from_rest_value(s_over_b, w, period_s);  // its rate [rad/s]
  return j.motor_inertia * xdd + j.motor_damping * xd +
         (j.stiffness * delta + j.joint_damping * delta_d) / N;
}

MotorFeedforward motor_feedforward(const NominalJoints& joints,
                                   const model::JointTrajectory& traj) {
  check_trajectory(traj);
  const Eigen::Index n = traj.derivative[0].cols();
  const double T = traj.period_s;
  MotorFeedforward ff{JointSeries(kJoints, n), JointSeries(kJoints, n), JointSeries(kJoints, n),
                      JointSeries(kJoints, n)};
  for (int i = 0; i < kJoints; ++i) {
    const ElasticJoint& j = joints[static_cast<std::size_t>(i)];
    std::array<Signal, 5> d;
    for (std::size_t k = 0; k < 5; ++k) d[k] = traj.derivative[k].row(i).transpose();
    ff.q_md.row(i) = motor_from_load(j, d[0], d[1], d[2], T).transpose();
    ff.qd_md.row(i) = motor_from_load(j, d[1], d[2], d[3], T).transpose();
    ff.qdd_md.row(i) = motor_from_load(j, d[2], d[3], d[4], T).transpose();
    const Signal tau = j.motor_inertia * ff.qdd_md.row(i).transpose() +
                       j.motor_damping * ff.qd_md.row(i).transpose() +
                       (j.load_inertia * d[2] + j.load_damping * d[1]) / j.gear_ratio;
    ff.tau_md.row(i) = tau.transpose();
  }
  return ff;
}

JointSeries reference_torque(const NominalJoints& joints, const JointSeries& r_q,
                             double period_s) {
  JointSeries tau(kJoints, r_q.cols());
  for (int i = 0; i < kJoints; ++i) {
    const Signal r = r_q.row(i).transpose();
    tau.row(i) = torque_from_motor_motion(joints[static_cast<std::size_t>(i)],
                                          central_derivative(r, period_s),
                                          central_second_derivative(r, period_s), period_s)
                     .transpose();
  }
  return tau;
}

InitialUpdates initial_updates(const config::RobotConfig& cfg, const model::RobotModel& robot,
                               const model::JointTrajectory& traj) {
  check_trajectory(traj);
  const NominalJoints joints = model::elastic_joints(cfg);
  const MotorFeedforward ff = motor_feedforward(joints, traj);
  const Eigen::Index n = traj.derivative[0].cols();
  InitialUpdates u{JointSeries(kJoints, n), JointSeries(kJoints, n), JointSeries(kJoints, n),
                   JointSeries(kJoints, n)};
  model::ModelWorkspace ws(robot);
  for (Eigen::Index c = 0; c < n; ++c) {
    const model::JointVector q = traj.q().col(c);
    const model::JointVector qd = traj.qd().col(c);
    const model::JointVector qdd = traj.qdd().col(c);
    const model::JointVector rigid = model::inverse_dynamics(robot, ws, q, qd, qdd);
    for (int i = 0; i < kJoints; ++i) {
      const ElasticJoint& j = joints[static_cast<std::size_t>(i)];
      const double tau_ld = rigid(i) + j.load_damping * qd(i) + j.load_coulomb * j.load_coulomb_sign(qd(i));
      u.tau_ld(i, c) = tau_ld;                                                      // (11)
      u.r_q(i, c) = j.gear_ratio / j.stiffness *
                    (tau_ld - j.load_inertia * qdd(i) - j.load_damping * qd(i));    // (9)
      const double tau_md = j.motor_inertia * ff.qdd_md(i, c) + j.motor_damping * ff.qd_md(i, c) +
                            j.motor_coulomb * j.motor_coulomb_sign(ff.qd_md(i, c));  // (12)
      u.tau_ff(i, c) = tau_md + tau_ld / j.gear_ratio;                              // (13)
    }
  }
  u.tau_nl = u.tau_ff - ff.tau_md - reference_torque(joints, u.r_q, traj.period_s);  // (10)
  return u;
}

control::Tables make_tables(const config::RobotConfig& cfg, const NominalJoints& joints,
                            const model::JointTrajectory& traj, const JointSeries& r_q,
                            const JointSeries& tau_nl, std::uint32_t iteration,
                            std::size_t* clamped) {
  check_period(cfg, traj.period_s);
  if (clamped != nullptr) *clamped = 0;
  const MotorFeedforward ff = motor_feedforward(joints, traj);
  const Eigen::Index n = traj.derivative[0].cols();
  if (r_q.cols() != n || tau_nl.cols() != n) {
    std::ostringstream m;
    m << "make_tables: r_q has " << r_q.cols() << " and tau_nl " << tau_nl.cols()
      << " samples, the trajectory '" << traj.name << "' " << n;
    throw std::invalid_argument(m.str());
  }
  const JointSeries qref = ff.q_md + r_q;
  const JointSeries tauff = ff.tau_md + reference_torque(joints, r_q, traj.period_s) + tau_nl;

  control::TablesHeader h;
  h.robot = cfg.robot;
  h.trajectory = traj.name;
  h.sample_period_s = traj.period_s;
  h.joints = static_cast<std::size_t>(kJoints);
  h.iteration = iteration;
  h.samples = static_cast<std::size_t>(n);
  control::Tables t = control::Tables::zeros(h);
  for (Eigen::Index c = 0; c < n; ++c) {
    for (int i = 0; i < kJoints; ++i) {
      const config::JointConfig& jc = cfg.joints[static_cast<std::size_t>(i)];
      const double N = jc.gear_ratio;
      const double lo = jc.limits.position_min_rad * N;
      const double hi = jc.limits.position_max_rad * N;
      const double tmax = jc.limits.torque_Nm;
      const std::size_t at = t.at(static_cast<std::size_t>(c), static_cast<std::size_t>(i));
      const double q = qref(i, c);
      double tau = tauff(i, c);
      double tau_nl_ic = tau_nl(i, c);
      if (clamped != nullptr && std::isfinite(tau) && std::abs(tau) > tmax) {
        // Saturate as the drive would (0x6072), and record the τ_nl that gives the played value.
        const double sat = std::clamp(tau, -tmax, tmax);
        tau_nl_ic += sat - tau;
        tau = sat;
        ++*clamped;
      }
      if (!std::isfinite(q) || q < lo || q > hi) {
        std::ostringstream m;
        m << "tables of iteration " << iteration << ": joint " << jc.name << " (" << i + 1
          << ") sample " << c << " (t = " << traj.time_s(static_cast<std::size_t>(c))
          << " s): qref " << q << " rad is outside the motor-side position limits [" << lo
          << ", " << hi << "] rad (load-side limits × gear ratio " << N << ", " << cfg.source
          << ":" << jc.line << ")";
        throw LimitError(m.str());
      }
      if (!std::isfinite(tau) || std::abs(tau) > tmax) {
        std::ostringstream m;
        m << "tables of iteration " << iteration << ": joint " << jc.name << " (" << i + 1
          << ") sample " << c << " (t = " << traj.time_s(static_cast<std::size_t>(c))
          << " s): |tauff| = " << std::abs(tau) << " Nm exceeds the torque limit " << tmax
          << " Nm (" << cfg.source << ":" << jc.line << ")";
        throw LimitError(m.str());
      }
      t.reference_rad[at] = q;
      t.feedforward_Nm[at] = tau;
      t.r_q_rad[at] = r_q(i, c);
      t.tau_nl_Nm[at] = tau_nl_ic;
    }
  }
  control::check_tables(t, cfg);
  return t;
}

control::Tables initial_tables(const config::RobotConfig& cfg, const model::RobotModel& robot,
                               const model::JointTrajectory& traj) {
  check_period(cfg, traj.period_s);
  const InitialUpdates u = initial_updates(cfg, robot, traj);
  return make_tables(cfg, model::elastic_joints(cfg), traj, u.r_q, u.tau_nl, 0);
}

JointSeries series_from_column(const std::vector<double>& column, std::size_t samples) {
  const auto n = static_cast<std::size_t>(kJoints);
  if (column.size() != samples * n) {
    std::ostringstream m;
    m << "tables column has " << column.size() << " values, expected " << samples << " × " << n;
    throw std::invalid_argument(m.str());
  }
  JointSeries s(kJoints, static_cast<Eigen::Index>(samples));
  for (std::size_t c = 0; c < samples; ++c) {
    for (std::size_t i = 0; i < n; ++i) {
      s(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(c)) = column[c * n + i];
    }
  }
  return s;
}

}  // namespace ilcan::ilc
