// The rotation of one revolute joint of RigidBodyDynamics, R = R_{B(k-1)B(k)}(q), and its
// products, with a fast path for elementary joints. Private to model/src.
#pragma once

#include "ilcan/model/types.hpp"

namespace ilcan::model::detail {

// An elementary joint (T_k's rotation exactly 1 and its axis exactly σ e_i: every joint of a
// ROS-Industrial style URDF such as config/m16ib20.urdf) is a rotation by σ q about e_i. With
// (i, j, k) the cyclic order starting at i, c = cos q and s = σ sin q, its rows are
//   e_iᵀ,  c e_jᵀ − s e_kᵀ,  s e_jᵀ + c e_kᵀ
// (the general A + cos q B + sin q C has exactly these entries and exact zeros elsewhere), so its
// products take 4 multiplications where the matrix takes 9 and round as the matrix product does:
// each result is the same sum of the same two nonzero terms, the dropped terms are exact zeros
// (checked: the seed-1 study's output was byte-identical). The axis is a template argument, one
// switch per product, so the indices are constants and the vectors stay in registers (with run-
// time indices the lockstep ran 1.5× slower). A general joint keeps its matrix. The four switches
// are written out on purpose: one dispatcher taking generic lambdas made RigidBodyBoth 1.7×
// slower with g++ 12 -O3 (measured in alternating runs: 688 against 388 ns).

template <int I>
Vector3d rotate_e(double c, double s, const Vector3d& v) noexcept {  // R v
  constexpr int J = (I + 1) % 3;
  constexpr int K = (I + 2) % 3;
  Vector3d r;
  r(I) = v(I);
  r(J) = c * v(J) - s * v(K);
  r(K) = s * v(J) + c * v(K);
  return r;
}

template <int I>
Vector3d rotate_transpose_e(double c, double s, const Vector3d& v) noexcept {  // Rᵀ v
  constexpr int J = (I + 1) % 3;
  constexpr int K = (I + 2) % 3;
  Vector3d r;
  r(I) = v(I);
  r(J) = c * v(J) + s * v(K);
  r(K) = c * v(K) - s * v(J);
  return r;
}

template <int I>
Matrix3d conjugate_e(double c, double s, const Matrix3d& X) noexcept {  // (R X) Rᵀ
  constexpr int J = (I + 1) % 3;
  constexpr int K = (I + 2) % 3;
  Matrix3d T;  // R X, row by row
  T.row(I) = X.row(I);
  T.row(J) = c * X.row(J) - s * X.row(K);
  T.row(K) = s * X.row(J) + c * X.row(K);
  Matrix3d P;  // T Rᵀ, column by column
  P.col(I) = T.col(I);
  P.col(J) = c * T.col(J) - s * T.col(K);
  P.col(K) = s * T.col(J) + c * T.col(K);
  return P;
}

template <int I>
Matrix3d right_multiply_e(double c, double s, const Matrix3d& X) noexcept {  // X R
  constexpr int J = (I + 1) % 3;
  constexpr int K = (I + 2) % 3;
  Matrix3d P;
  P.col(I) = X.col(I);
  P.col(J) = c * X.col(J) + s * X.col(K);
  P.col(K) = c * X.col(K) - s * X.col(J);
  return P;
}

struct JointRotation {
  int axis = -1;      //!< axis of an elementary joint; −1: general (R below)
  double c = 1.0;     //!< cos q
  double s = 0.0;     //!< σ sin q
  double sign = 1.0;  //!< σ of an elementary joint
  Matrix3d R;         //!< general joints only

  //! aᵀ v for the joint's axis a (σ v_i for an elementary one: what the dot product gives).
  [[nodiscard]] double axis_dot(const Vector3d& a, const Vector3d& v) const noexcept {
    return axis >= 0 ? sign * v(axis) : a.dot(v);
  }
  //! X a for the joint's axis a (σ X e_i for an elementary one).
  [[nodiscard]] Vector3d times_axis(const Matrix3d& X, const Vector3d& a) const noexcept {
    return axis >= 0 ? Vector3d(sign * X.col(axis)) : Vector3d(X * a);
  }

  //! R v
  [[nodiscard]] Vector3d apply(const Vector3d& v) const noexcept {
    switch (axis) {
      case 0:
        return rotate_e<0>(c, s, v);
      case 1:
        return rotate_e<1>(c, s, v);
      case 2:
        return rotate_e<2>(c, s, v);
      default:
        return R * v;
    }
  }
  //! Rᵀ v
  [[nodiscard]] Vector3d apply_transpose(const Vector3d& v) const noexcept {
    switch (axis) {
      case 0:
        return rotate_transpose_e<0>(c, s, v);
      case 1:
        return rotate_transpose_e<1>(c, s, v);
      case 2:
        return rotate_transpose_e<2>(c, s, v);
      default:
        return R.transpose() * v;
    }
  }
  //! (R X) Rᵀ, associated as the matrix product R * X * Rᵀ is evaluated.
  [[nodiscard]] Matrix3d conjugate(const Matrix3d& X) const noexcept {
    switch (axis) {
      case 0:
        return conjugate_e<0>(c, s, X);
      case 1:
        return conjugate_e<1>(c, s, X);
      case 2:
        return conjugate_e<2>(c, s, X);
      default:
        return R * X * R.transpose();
    }
  }
  //! X R
  [[nodiscard]] Matrix3d right_multiply(const Matrix3d& X) const noexcept {
    switch (axis) {
      case 0:
        return right_multiply_e<0>(c, s, X);
      case 1:
        return right_multiply_e<1>(c, s, X);
      case 2:
        return right_multiply_e<2>(c, s, X);
      default:
        return X * R;
    }
  }
};

}  // namespace ilcan::model::detail
