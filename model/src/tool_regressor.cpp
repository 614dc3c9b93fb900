// The tool regressor (tool_regressor.hpp).
#include "ilcan/model/tool_regressor.hpp"

#include <array>

#include "ilcan/model/kinematics.hpp"

namespace ilcan::model {
namespace {

Matrix3d skew(const Vector3d& v) {
  Matrix3d s;
  s << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return s;
}

//! L(w) with I w = L(w) (I_xx, I_xy, I_xz, I_yy, I_yz, I_zz).
Eigen::Matrix<double, 3, 6> inertia_map(const Vector3d& w) {
  Eigen::Matrix<double, 3, 6> l;
  l << w.x(), w.y(), w.z(), 0, 0, 0,  //
      0, w.x(), 0, w.y(), w.z(), 0,   //
      0, 0, w.x(), 0, w.y(), w.z();
  return l;
}

}  // namespace

const char* tool_parameter_name(int index) noexcept {
  static constexpr std::array<const char*, kToolParameters> kNames = {
      "m", "h_x", "h_y", "h_z", "I_xx", "I_xy", "I_xz", "I_yy", "I_yz", "I_zz"};
  return index >= 0 && index < kToolParameters ? kNames[static_cast<std::size_t>(index)] : "?";
}

ToolParameters tool_parameters(double mass, const Vector3d& p_EC, const Matrix3d& I_C) noexcept {
  const Matrix3d I = I_C + mass * (p_EC.squaredNorm() * Matrix3d::Identity() - p_EC * p_EC.transpose());
  ToolParameters p;
  p << mass, mass * p_EC, I(0, 0), I(0, 1), I(0, 2), I(1, 1), I(1, 2), I(2, 2);
  return p;
}

ToolRegressor tool_regressor(const RobotModel& model, ModelWorkspace& ws, const JointVector& q,
                             const JointVector& qd, const JointVector& qdd) noexcept {
  const Isometry3d X = pose_WE(model, ws, q);
  const Jacobian J = jacobian_WE(model, ws, q);
  const Vector6 acc = J * qdd + jacobian_dot_qdot_WE(model, ws, q, qd);
  const Matrix3d R = X.rotation();
  const Vector3d w = R.transpose() * (J.bottomRows<3>() * qd);
  const Vector3d alpha = R.transpose() * acc.tail<3>();
  const Vector3d a = R.transpose() * (acc.head<3>() - gravity_W());
  Eigen::Matrix<double, 6, kToolParameters> A = Eigen::Matrix<double, 6, kToolParameters>::Zero();
  A.block<3, 1>(0, 0) = a;                                       // f = m a
  A.block<3, 3>(0, 1) = skew(alpha) + skew(w) * skew(w);        //   + α × h + ω × (ω × h)
  A.block<3, 3>(3, 1) = -skew(a);                                // n = h × a = −a × h
  A.block<3, 6>(3, 4) = inertia_map(alpha) + skew(w) * inertia_map(w);  //   + I α + ω × I ω
  Eigen::Matrix<double, 6, 6> Rb = Eigen::Matrix<double, 6, 6>::Zero();
  Rb.topLeftCorner<3, 3>() = R;
  Rb.bottomRightCorner<3, 3>() = R;
  return J.transpose() * Rb * A;
}

}  // namespace ilcan::model
