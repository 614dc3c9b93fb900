// Eq. (35) in the form (35'): q̂_l^o = q_m/N − (D̂_J s + K̂_J)⁻¹ [N τ_e]. See rough_estimate.hpp.
#include "ilcan/estimation/rough_estimate.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

namespace ilcan::estimation {
namespace {

double sgn_deadband(double v, double threshold) {
  if (std::abs(v) <= threshold) return 0.0;
  return v > 0 ? 1.0 : -1.0;
}

void check_joint(const model::ElasticJoint& j, int index) {
  const auto finite = [](double x) { return std::isfinite(x); };
  const std::string where = "rough_load_estimate: joint " + std::to_string(index + 1) + ": ";
  if (!(j.gear_ratio > 0) || !finite(j.gear_ratio)) {
    throw std::invalid_argument(where + "gear ratio N = " + std::to_string(j.gear_ratio) +
                                "; expected finite > 0");
  }
  if (!(j.stiffness > 0) || !finite(j.stiffness)) {
    throw std::invalid_argument(where + "stiffness K_J = " + std::to_string(j.stiffness) +
                                " Nm/rad; expected finite > 0");
  }
  if (!(j.joint_damping >= 0) || !finite(j.joint_damping)) {
    throw std::invalid_argument(where + "joint damping D_J = " + std::to_string(j.joint_damping) +
                                " Nm s/rad; expected finite >= 0");
  }
  if (!finite(j.motor_inertia) || !finite(j.motor_damping) || !finite(j.motor_coulomb)) {
    throw std::invalid_argument(where + "M_m, D_m or F_mc is not finite");
  }
}

}  // namespace

model::JointSeries euler_velocity(const model::JointSeries& x, double period_s) {
  const Eigen::Index n = x.cols();
  model::JointSeries v(model::kJoints, n);
  if (n == 0) return v;
  if (n == 1) {
    v.setZero();
    return v;
  }
  v.rightCols(n - 1) = (x.rightCols(n - 1) - x.leftCols(n - 1)) / period_s;
  v.col(0) = v.col(1);
  return v;
}

Eigen::VectorXd euler_velocity(const Eigen::VectorXd& x, double period_s) {
  const Eigen::Index n = x.size();
  Eigen::VectorXd v(n);
  if (n == 0) return v;
  if (n == 1) {
    v.setZero();
    return v;
  }
  v.tail(n - 1) = (x.tail(n - 1) - x.head(n - 1)) / period_s;
  v(0) = v(1);
  return v;
}

model::JointSeries second_difference(const model::JointSeries& x, double period_s) {
  const Eigen::Index n = x.cols();
  model::JointSeries a = model::JointSeries::Zero(model::kJoints, n);
  if (n < 3) return a;
  a.middleCols(1, n - 2) =
      (x.rightCols(n - 2) - 2.0 * x.middleCols(1, n - 2) + x.leftCols(n - 2)) /
      (period_s * period_s);
  a.col(0) = a.col(1);
  a.col(n - 1) = a.col(n - 2);
  return a;
}

Eigen::VectorXd rough_load_position(const model::ElasticJoint& joint, double period_s,
                                    const Eigen::VectorXd& q_m, const Eigen::VectorXd& qd_m,
                                    const Eigen::VectorXd& tau_m, const Eigen::VectorXd& qdd_md,
                                    const RoughEstimateOptions& options) {
  const Eigen::Index n = q_m.size();
  const double N = joint.gear_ratio;
  // v_k = N τ_e(k): the load-side joint torque implied by the motor-side balance of (3a).
  Eigen::VectorXd v(n);
  for (Eigen::Index k = 0; k < n; ++k) {
    const double sign = options.coulomb_sign == CoulombSign::kSmoothed
                            ? joint.motor_coulomb_sign(qd_m(k))
                            : sgn_deadband(qd_m(k), options.coulomb_velocity_threshold_rad_s);
    const double tau_e = tau_m(k) - joint.motor_inertia * qdd_md(k) -
                         joint.motor_damping * qd_m(k) - joint.motor_coulomb * sign;
    v(k) = N * tau_e;
  }
  return q_m / N - joint_lag(joint, period_s, v);
}

Eigen::VectorXd joint_lag(const model::ElasticJoint& joint, double period_s,
                          const Eigen::VectorXd& v) {
  // z = (D s + K)⁻¹ v, exact for piecewise-linear v.
  const Eigen::Index n = v.size();
  const double K = joint.stiffness;
  const double D = joint.joint_damping;
  Eigen::VectorXd z(n);
  if (n > 0) z(0) = v(0) / K;
  if (D > 0) {
    const double tau = D / K;
    const double a = std::exp(-period_s / tau);
    const double c1 = 1.0 - a;
    const double c2 = 1.0 - tau * (1.0 - a) / period_s;
    for (Eigen::Index k = 0; k + 1 < n; ++k) {
      z(k + 1) = a * z(k) + (c1 * v(k) + c2 * (v(k + 1) - v(k))) / K;
    }
  } else {
    z = v / K;
  }
  return z;
}

RoughEstimate rough_load_estimate(const std::array<model::ElasticJoint, model::kJoints>& joints,
                                  double period_s, const model::JointSeries& q_m,
                                  const model::JointSeries& tau_m,
                                  const model::JointSeries& qdd_md,
                                  const RoughEstimateOptions& options) {
  if (!(period_s > 0) || !std::isfinite(period_s)) {
    throw std::invalid_argument("rough_load_estimate: period " + std::to_string(period_s) +
                                " s; expected a finite period > 0");
  }
  const Eigen::Index n = q_m.cols();
  if (n == 0) throw std::invalid_argument("rough_load_estimate: q_m has no samples");
  if (tau_m.cols() != n || qdd_md.cols() != n) {
    throw std::invalid_argument("rough_load_estimate: q_m has " + std::to_string(n) +
                                " samples, tau_m " + std::to_string(tau_m.cols()) +
                                ", qdd_md " + std::to_string(qdd_md.cols()) +
                                "; expected the same number");
  }
  for (int i = 0; i < model::kJoints; ++i) check_joint(joints[static_cast<std::size_t>(i)], i);
  if (!(options.coulomb_velocity_threshold_rad_s >= 0)) {
    throw std::invalid_argument(
        "rough_load_estimate: coulomb_velocity_threshold_rad_s must be >= 0");
  }

  RoughEstimate r;
  r.qd_m = euler_velocity(q_m, period_s);
  // The motor acceleration and the torque paired with it (rough_estimate.hpp).
  const bool measured = options.motor_acceleration == MotorAcceleration::kMeasured;
  model::JointSeries acc;
  model::JointSeries tau;
  if (measured) {
    acc = second_difference(q_m, period_s);
    tau = tau_m;
    if (n > 1) tau.rightCols(n - 1) = 0.5 * (tau_m.rightCols(n - 1) + tau_m.leftCols(n - 1));
  }
  const model::JointSeries& acc_used = measured ? acc : qdd_md;
  const model::JointSeries& tau_used = measured ? tau : tau_m;
  r.q_l.resize(model::kJoints, n);
  r.deflection_inertia.resize(model::kJoints, n);
  r.deflection_coulomb.resize(model::kJoints, n);
  for (int i = 0; i < model::kJoints; ++i) {
    const Eigen::VectorXd qi = q_m.row(i).transpose();
    const Eigen::VectorXd qdi = r.qd_m.row(i).transpose();
    const Eigen::VectorXd ti = tau_used.row(i).transpose();
    const Eigen::VectorXd ai = acc_used.row(i).transpose();
    const model::ElasticJoint& ji = joints[static_cast<std::size_t>(i)];
    r.q_l.row(i) = rough_load_position(ji, period_s, qi, qdi, ti, ai, options).transpose();
    Eigen::VectorXd vm(n), vf(n);
    for (Eigen::Index k = 0; k < n; ++k) {
      vm(k) = ji.gear_ratio * ji.motor_inertia * ai(k);
      vf(k) = ji.gear_ratio * ji.motor_coulomb *
              (options.coulomb_sign == CoulombSign::kSmoothed
                   ? ji.motor_coulomb_sign(qdi(k))
                   : sgn_deadband(qdi(k), options.coulomb_velocity_threshold_rad_s));
    }
    r.deflection_inertia.row(i) = joint_lag(ji, period_s, vm).transpose();
    r.deflection_coulomb.row(i) = joint_lag(ji, period_s, vf).transpose();
  }
  r.qd_l = euler_velocity(r.q_l, period_s);
  return r;
}

}  // namespace ilcan::estimation
