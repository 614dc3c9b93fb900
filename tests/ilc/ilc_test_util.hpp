// Shared helpers of the ilc tests: the shipped configuration and robot, a smooth rest-to-rest
// joint trajectory with exact derivatives up to 4th order, and a sample-by-sample stepper of a
// DiscreteTransferFunction (for closed-loop simulation with the real PID).
#pragma once

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <random>
#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>
#include <vector>

#include "ilcan/config/robot_config.hpp"
#include "ilcan/model/joint_trajectory.hpp"
#include "ilcan/model/robot_model.hpp"
#include "ilcan/model/transfer_function.hpp"
#include "test_options.hpp"

namespace ilcan::ilc::testing {

inline const config::RobotConfig& default_config() {
  static const config::RobotConfig cfg =
      config::load_robot_config(std::string(ILCAN_SOURCE_DIR) + "/config/default.yaml");
  return cfg;
}

inline const model::RobotModel& m16ib20() {
  static const model::RobotModel m = model::RobotModel::from_config(default_config());
  return m;
}

//! Home posture of default.yaml's comment: [0, 0, 0, 0, −90°, 0] [rad].
inline model::JointVector home() {
  model::JointVector q = model::JointVector::Zero();
  q(4) = -std::numbers::pi / 2;
  return q;
}

//! d-th derivative of the degree-9 smooth step s(τ) = 126τ⁵ − 420τ⁶ + 540τ⁷ − 315τ⁸ + 70τ⁹
//! (derivatives 1…4 vanish at τ = 0 and 1), with respect to τ.
inline double smooth_step(double tau, int d) {
  if (tau <= 0) return 0;
  if (tau >= 1) return d == 0 ? 1 : 0;
  const std::array<double, 10> c = {0, 0, 0, 0, 0, 126, -420, 540, -315, 70};
  double v = 0;
  for (int p = d; p < 10; ++p) {
    double f = 1;
    for (int k = 0; k < d; ++k) f *= p - k;
    v += c[static_cast<std::size_t>(p)] * f * std::pow(tau, p - d);
  }
  return v;
}

//! Rest (0.2 s), move by `amplitude` in `move_s`, hold 0.2 s, move back, rest 0.2 s; sampled
//! at T, with the exact derivatives.
inline model::JointTrajectory out_and_back(const model::JointVector& q0,
                                           const model::JointVector& amplitude, double move_s,
                                           double period_s = 1e-3) {
  const double rest = 0.2;
  const double total = 3 * rest + 2 * move_s;
  const auto n = static_cast<Eigen::Index>(std::llround(total / period_s)) + 1;
  model::JointTrajectory t;
  t.name = "out-and-back";
  t.period_s = period_s;
  for (auto& d : t.derivative) d.setZero(model::kJoints, n);
  for (Eigen::Index c = 0; c < n; ++c) {
    const double time = static_cast<double>(c) * period_s;
    const double t1 = (time - rest) / move_s;
    const double t2 = (time - 2 * rest - move_s) / move_s;
    for (int d = 0; d < 5; ++d) {
      const double scale = std::pow(1.0 / move_s, d);
      const double s = scale * (smooth_step(t1, d) - smooth_step(t2, d));
      for (int i = 0; i < model::kJoints; ++i) {
        t.derivative[static_cast<std::size_t>(d)](i, c) = (d == 0 ? q0(i) : 0.0) + amplitude(i) * s;
      }
    }
  }
  t.p_WE.setZero(3, n);
  return t;
}

//! Direct form II transposed, one sample at a time. Only strictly proper H (b0 = 0), so the
//! output of sample j is known before the input of sample j is chosen.
class Stepper {
 public:
  explicit Stepper(const model::DiscreteTransferFunction& h) {
    a_ = h.den();
    b_.assign(a_.size(), 0.0);
    const std::size_t off = a_.size() - h.num().size();
    for (std::size_t i = 0; i < h.num().size(); ++i) b_[off + i] = h.num()[i];
    const double a0 = a_[0];
    for (double& v : a_) v /= a0;
    for (double& v : b_) v /= a0;
    if (std::abs(b_[0]) > 1e-12) throw std::invalid_argument("Stepper: H not strictly proper");
    s_.assign(a_.size(), 0.0);
  }
  [[nodiscard]] double output() const { return s_[0]; }
  void update(double u) {
    const double y = s_[0];
    for (std::size_t i = 0; i + 1 < s_.size(); ++i) {
      s_[i] = (i + 1 < s_.size() - 1 ? s_[i + 1] : 0.0) + b_[i + 1] * u - a_[i + 1] * y;
    }
  }

 private:
  std::vector<double> a_, b_, s_;
};

}  // namespace ilcan::ilc::testing
