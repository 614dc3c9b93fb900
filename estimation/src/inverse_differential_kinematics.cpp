// Eq. (37)–(41): accelerometer to joint accelerations. See inverse_differential_kinematics.hpp.
#include "ilcan/estimation/inverse_differential_kinematics.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <cmath>
#include <limits>

namespace ilcan::estimation {

namespace {

//! Eq. (39) with damping near singularity for R stacked rows (3: the accelerometer's, 6: with
//! the gyroscope's; see the header).
template <int R>
IdkStep damped_min_norm(const Eigen::Matrix<double, R, model::kJoints>& A,
                        const Eigen::Matrix<double, R, 1>& b, const model::JointVector& qdd_desired,
                        const IdkOptions& options) noexcept {
  using MatrixR = Eigen::Matrix<double, R, R>;
  IdkStep step;
  const MatrixR AAt = A * A.transpose();
  // Eigenvalues of A Aᵀ are the squared singular values of A (ascending).
  Eigen::SelfAdjointEigenSolver<MatrixR> es;
  if constexpr (R == 3) {
    es.computeDirect(AAt, Eigen::EigenvaluesOnly);
  } else {
    es.compute(AAt, Eigen::EigenvaluesOnly);
  }
  const double ev_min = std::max(es.eigenvalues()(0), 0.0);
  const double ev_max = es.eigenvalues()(R - 1);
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
  const Eigen::Matrix<double, R, 1> residual = b - A * qdd_desired;
  const MatrixR G = AAt + lambda2 * MatrixR::Identity();
  const Eigen::Matrix<double, R, 1> y = G.llt().solve(residual);
  step.qdd = qdd_desired + A.transpose() * y;
  return step;
}

}  // namespace

IdkStep min_norm_acceleration(const model::TranslationalJacobian& A, const model::Vector3d& b,
                              const model::JointVector& qdd_desired,
                              const IdkOptions& options) noexcept {
  return damped_min_norm<3>(A, b, qdd_desired, options);
}

IdkStep min_norm_acceleration6(const Eigen::Matrix<double, 6, model::kJoints>& A,
                               const Eigen::Matrix<double, 6, 1>& b,
                               const model::JointVector& qdd_desired,
                               const IdkOptions& options) noexcept {
  return damped_min_norm<6>(A, b, qdd_desired, options);
}

IdkResult inverse_differential_kinematics(const model::RobotModel& model,
                                          model::ModelWorkspace& ws, double period_s,
                                          const model::JointSeries& q_l_rough,
                                          const model::JointSeries& qd_l_rough,
                                          const model::PointSeries& f_S,
                                          const IdkOptions& options) {
  return inverse_differential_kinematics(model, ws, period_s, q_l_rough, qd_l_rough, f_S,
                                         model::PointSeries(3, 0), options);
}

IdkResult inverse_differential_kinematics(const model::RobotModel& model,
                                          model::ModelWorkspace& ws, double period_s,
                                          const model::JointSeries& q_l_rough,
                                          const model::JointSeries& qd_l_rough,
                                          const model::PointSeries& f_S,
                                          const model::PointSeries& w_S,
                                          const IdkOptions& options) {
  const bool gyro = options.use_gyroscope && w_S.cols() == q_l_rough.cols() && w_S.cols() > 0;
  const double ell = options.gyro_row_scale_m;
  const Eigen::Index n = q_l_rough.cols();
  IdkResult r;
  r.qdd_l.resize(model::kJoints, n);
  r.qd_l.resize(model::kJoints, n);
  r.pdd_WS.resize(3, n);
  r.condition_number.resize(n);
  if (options.bias_sensitivity) r.qdd_per_accel_bias.resize(3 * model::kJoints, n);
  if (options.bias_sensitivity && gyro) r.qd_per_gyro_bias.resize(3 * model::kJoints, n);
  if (n == 0) return r;
  model::JointVector qd_prev = qd_l_rough.col(0);        // q̂̇_l(j−1), eq. (37)
  if (gyro) {
    // Start the integration on the gyroscope too: q̂̇_l(−1) = the minimum-norm change of
    // q̂̇_l^o(0) with J_ω q̇ = ω_WS(0) (else the first q̂̈_l carries the rough velocity's error
    // divided by Δt, a velocity step the KKF would take as real).
    const model::ImuKinematics k0 =
        model::imu_kinematics(model, ws, q_l_rough.col(0), qd_l_rough.col(0));
    const auto Jw = k0.J_WS.bottomRows<3>();
    const model::Matrix3d G = Jw * Jw.transpose();
    const model::Vector3d res = k0.R_WS() * w_S.col(0) - Jw * qd_prev;
    if (G.determinant() > 1e-12) qd_prev += Jw.transpose() * G.llt().solve(res);
  }
  model::JointVector qd_rough_prev = qd_l_rough.col(0);  // q̂̇_l^o(j−1)
  r.accel_observability.setZero();
  for (Eigen::Index j = 0; j < n; ++j) {
    const model::JointVector q = q_l_rough.col(j);
    const model::JointVector qd = qd_l_rough.col(j);
    const model::ImuKinematics k = model::imu_kinematics(model, ws, q, qd);
    {
      // diag of the projector Āᵀ(Ā Āᵀ)⁻¹Ā onto the accelerometer's row space, per joint.
      const model::TranslationalJacobian A = k.Jbar_WS();
      const model::Matrix3d G = A * A.transpose();
      if (G.determinant() > 1e-12) {
        const Eigen::Matrix<double, 3, model::kJoints> X = G.llt().solve(A);
        r.accel_observability += (A.transpose() * X).diagonal();
      }
    }
    const model::Vector3d pdd = acceleration_W_from_imu(k.R_WS(), f_S.col(j));
    const model::Vector3d b = pdd - k.Jbar_dot_qdot_WS();
    const model::JointVector& base = options.literal_increment ? qd_rough_prev : qd_prev;
    const model::JointVector increment = (qd - base) / period_s;  // Δq̂̇_l(j), eq. (38)
    IdkStep step;
    if (gyro) {
      // Eq. (40) stacked with J_ω q̈ = (ω_WS(j) − J_ω q̂̇_l(j−1))/Δt (header, "Gyroscope").
      Eigen::Matrix<double, 6, model::kJoints> A6;
      Eigen::Matrix<double, 6, 1> b6;
      const auto Jw = k.J_WS.bottomRows<3>();
      A6.topRows<3>() = k.Jbar_WS();
      A6.bottomRows<3>() = ell * Jw;
      b6.head<3>() = b;
      b6.tail<3>() = ell * (k.R_WS() * w_S.col(j) - Jw * qd_prev) / period_s;
      step = min_norm_acceleration6(A6, b6, increment, options);
      if (options.bias_sensitivity) {
        const Eigen::Matrix<double, 6, 6> G =
            A6 * A6.transpose() +
            step.damping * step.damping * Eigen::Matrix<double, 6, 6>::Identity();
        Eigen::Matrix<double, 6, 6> E = Eigen::Matrix<double, 6, 6>::Zero();
        E.topLeftCorner<3, 3>() = k.R_WS();
        E.bottomRightCorner<3, 3>() = ell * k.R_WS();
        const Eigen::Matrix<double, model::kJoints, 6> sens = -A6.transpose() * G.llt().solve(E);
        for (int i = 0; i < model::kJoints; ++i) {
          r.qdd_per_accel_bias.block<3, 1>(3 * i, j) = sens.block<1, 3>(i, 0).transpose();
          r.qd_per_gyro_bias.block<3, 1>(3 * i, j) = sens.block<1, 3>(i, 3).transpose();
        }
      }
    } else {
      step = min_norm_acceleration(k.Jbar_WS(), b, increment, options);
      if (options.bias_sensitivity) {
        const model::TranslationalJacobian A = k.Jbar_WS();
        const model::Matrix3d G = A * A.transpose() + step.damping * step.damping *
                                                          model::Matrix3d::Identity();
        const Eigen::Matrix<double, model::kJoints, 3> sens =
            -A.transpose() * G.llt().solve(k.R_WS());
        for (int i = 0; i < model::kJoints; ++i)
          r.qdd_per_accel_bias.block<3, 1>(3 * i, j) = sens.row(i).transpose();
      }
    }
    r.qdd_l.col(j) = step.qdd;
    qd_prev += step.qdd * period_s;
    r.qd_l.col(j) = qd_prev;
    r.pdd_WS.col(j) = pdd;
    r.condition_number(j) = step.condition_number;
    if (step.damping > 0) ++r.damped_samples;
    qd_rough_prev = qd;
  }
  r.max_condition_number = r.condition_number.maxCoeff();
  r.accel_observability /= static_cast<double>(n);
  return r;
}

}  // namespace ilcan::estimation
