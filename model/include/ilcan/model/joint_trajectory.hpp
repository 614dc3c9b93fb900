// A sampled joint-space trajectory on the control-period grid: the desired load-side motion
// q_ld and its time derivatives up to 4th order (the feedforward of eq. 9–13 needs q⃛ and q⁗
// through the inverse elastic-joint model), plus the Cartesian TCP reference it came from.
// Columns are samples (one sample grid at the control period, ARCHITECTURE.md), rows joints.
// This is the vocabulary the trajectory generator, the feedforward design, the learning and the
// experiment share.
#pragma once

#include <array>
#include <cstddef>
#include <string>

#include <Eigen/Core>

#include "ilcan/model/types.hpp"

namespace ilcan::model {

//! kJoints × M matrix: column j is sample j.
using JointSeries = Eigen::Matrix<double, kJoints, Eigen::Dynamic>;
//! 3 × M matrix: column j is a Cartesian point of sample j [m].
using PointSeries = Eigen::Matrix<double, 3, Eigen::Dynamic>;

struct JointTrajectory {
  std::string name;      //!< trajectory name (goes into the tables header)
  double period_s = 0;   //!< sample period T [s]
  //! derivative[d] is the d-th time derivative of the load-side joint angles, d = 0…4:
  //! [rad], [rad/s], [rad/s²], [rad/s³], [rad/s⁴]; every entry kJoints × samples().
  std::array<JointSeries, 5> derivative;
  PointSeries p_WE;      //!< TCP reference position p_WE(t_j) in W [m], 3 × samples()
  Isometry3d X_WE_start = Isometry3d::Identity();  //!< pose at the first sample

  [[nodiscard]] std::size_t samples() const noexcept {
    return static_cast<std::size_t>(derivative[0].cols());
  }
  [[nodiscard]] const JointSeries& q() const noexcept { return derivative[0]; }
  [[nodiscard]] const JointSeries& qd() const noexcept { return derivative[1]; }
  [[nodiscard]] const JointSeries& qdd() const noexcept { return derivative[2]; }
  [[nodiscard]] double time_s(std::size_t j) const noexcept {
    return static_cast<double>(j) * period_s;
  }
};

}  // namespace ilcan::model
