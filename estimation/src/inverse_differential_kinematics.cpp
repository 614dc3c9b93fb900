// Eq. (37)–(41): accelerometer to joint accelerations. See inverse_differential_kinematics.hpp.
#include "ilcan/estimation/inverse_differential_kinematics.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <cmath>
#include <limits>

namespace ilcan::estimation {

IdkStep min_norm_acceleration(const model::TranslationalJacobian& A, const model::Vector3d& b,
                              const model::JointVector& qdd_desired,
                              const IdkOptions& options) noexcept {
  IdkStep step;
  const model::Matrix3d AAt = A * A.transpose();
  // Eigenvalues of A Aᵀ are the squared singular values of A (ascending).
  Eigen::SelfAdjointEigenSolver<model::Matrix3d> es;
  es.computeDirect(AAt, Eigen::EigenvaluesOnly);
  const double ev_min = std::max(es.eigenvalues()(0), 0.0);
  const double ev_max = es.eigenvalues()(2);
  step.condition_number =
      ev_min > 0 ? ev_max / ev_min : std::numeric_limits<double>::infinity();
  const double sigma_min = std::sqrt(ev_min);
  const double eps = options.singular_value_threshold;
  double lambda2 = 0;
  if (sigma_min < eps) {
    const double r = sigma_min / eps;
    lambda2 = options.max_damping * options.max_damping * (1.0 - r * r);
  }
  step.damping = std::sqrt(lambda2);
  const model::Vector3d residual = b - A * qdd_desired;
  const model::Matrix3d G = AAt + lambda2 * model::Matrix3d::Identity();
  const model::Vector3d y = G.llt().solve(residual);
  step.qdd = qdd_desired + A.transpose() * y;
  return step;
}

IdkResult inverse_differential_kinematics(const model::RobotModel& model,
                                          model::ModelWorkspace& ws, double period_s,
                                          const model::JointSeries& q_l_rough,
                                          const model::JointSeries& qd_l_rough,
                                          const model::PointSeries& f_S,
                                          const IdkOptions& options) {
  const Eigen::Index n = q_l_rough.cols();
  IdkResult r;
  r.qdd_l.resize(model::kJoints, n);
  r.qd_l.resize(model::kJoints, n);
  r.pdd_WS.resize(3, n);
  r.condition_number.resize(n);
  if (n == 0) return r;
  model::JointVector qd_prev = qd_l_rough.col(0);        // q̂̇_l(j−1), eq. (37)
  model::JointVector qd_rough_prev = qd_l_rough.col(0);  // q̂̇_l^o(j−1)
  for (Eigen::Index j = 0; j < n; ++j) {
    const model::JointVector q = q_l_rough.col(j);
    const model::JointVector qd = qd_l_rough.col(j);
    const model::ImuKinematics k = model::imu_kinematics(model, ws, q, qd);
    const model::Vector3d pdd = acceleration_W_from_imu(k.R_WS(), f_S.col(j));
    const model::Vector3d b = pdd - k.Jbar_dot_qdot_WS();
    const model::JointVector& base = options.literal_increment ? qd_rough_prev : qd_prev;
    const model::JointVector increment = (qd - base) / period_s;  // Δq̂̇_l(j), eq. (38)
    const IdkStep step = min_norm_acceleration(k.Jbar_WS(), b, increment, options);
    r.qdd_l.col(j) = step.qdd;
    qd_prev += step.qdd * period_s;
    r.qd_l.col(j) = qd_prev;
    r.pdd_WS.col(j) = pdd;
    r.condition_number(j) = step.condition_number;
    if (step.damping > 0) ++r.damped_samples;
    qd_rough_prev = qd;
  }
  r.max_condition_number = r.condition_number.maxCoeff();
  return r;
}

}  // namespace ilcan::estimation
