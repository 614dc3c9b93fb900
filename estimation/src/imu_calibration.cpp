// IMU biases on the rest phases and the IMU latency by alignment. See imu_calibration.hpp.
#include "ilcan/estimation/imu_calibration.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "ilcan/estimation/rough_estimate.hpp"
#include "ilcan/model/kinematics.hpp"

namespace ilcan::estimation {
namespace {

// Centred moving average of 2h+1 samples, run twice (a triangle of 4h+1), ends shortened.
model::PointSeries low_pass(const model::PointSeries& x, Eigen::Index h) {
  model::PointSeries y = x;
  const Eigen::Index n = x.cols();
  for (int pass = 0; pass < 2; ++pass) {
    const model::PointSeries src = y;
    for (Eigen::Index j = 0; j < n; ++j) {
      const Eigen::Index a = std::max<Eigen::Index>(0, j - h), b = std::min<Eigen::Index>(n - 1, j + h);
      y.col(j) = src.middleCols(a, b - a + 1).rowwise().mean();
    }
  }
  return y;
}

}  // namespace

RestPhases rest_phases(const model::JointSeries& qdd_md) {
  RestPhases r;
  const auto n = static_cast<std::size_t>(qdd_md.cols());
  while (r.leading < n && qdd_md.col(static_cast<Eigen::Index>(r.leading)).isZero(0.0)) ++r.leading;
  if (r.leading == n) return r;  // no motion at all: all of it is the leading block
  while (r.trailing < n &&
         qdd_md.col(static_cast<Eigen::Index>(n - 1 - r.trailing)).isZero(0.0))
    ++r.trailing;
  return r;
}

model::PointSeries shifted(const model::PointSeries& x, double s) {
  const Eigen::Index n = x.cols();
  model::PointSeries y(x.rows(), n);
  for (Eigen::Index j = 0; j < n; ++j) {
    const double t = std::clamp(static_cast<double>(j) + s, 0.0, static_cast<double>(n - 1));
    const auto k = static_cast<Eigen::Index>(std::floor(t));
    const double a = t - static_cast<double>(k);
    y.col(j) = k + 1 < n ? ((1 - a) * x.col(k) + a * x.col(k + 1)).eval() : x.col(n - 1);
  }
  return y;
}

ImuCalibration calibrate_imu(const model::RobotModel& model, model::ModelWorkspace& ws,
                             double period_s, const model::JointSeries& q_l,
                             const model::JointSeries& qd_l, const model::JointSeries& qdd_md,
                             const model::PointSeries& f_S, const model::PointSeries& w_S,
                             const ImuCalibrationOptions& o) {
  ImuCalibration c;
  const Eigen::Index n = q_l.cols();
  if (n < 3) return c;
  model::PointSeries f = f_S;
  model::PointSeries w = w_S;
  if (o.latency) {
    const model::JointSeries qdd = second_difference(q_l, period_s);
    model::PointSeries f_hat(3, n);
    for (Eigen::Index j = 0; j < n; ++j)
      f_hat.col(j) = model::specific_force_S(model, ws, q_l.col(j), qd_l.col(j), qdd.col(j));
    if (o.low_pass_half_width > 0) {
      f_hat = low_pass(f_hat, o.low_pass_half_width);
    }
    const model::PointSeries f_cmp = o.low_pass_half_width > 0 ? low_pass(f, o.low_pass_half_width) : f;
    const int lo = -o.max_lead_samples, hi = o.max_lag_samples;
    const Eigen::Index margin = std::max(-lo, hi) + 2;
    std::vector<double> cost;
    for (int L = lo; L <= hi; ++L) {
      double sum = 0;
      for (Eigen::Index j = margin; j + margin < n; ++j) sum += (f_cmp.col(j + L) - f_hat.col(j)).squaredNorm();
      cost.push_back(sum);
    }
    if (n > 2 * margin + 10) {
      const auto best = static_cast<int>(std::min_element(cost.begin(), cost.end()) - cost.begin());
      double frac = 0;
      if (best > 0 && best + 1 < static_cast<int>(cost.size())) {
        const double cm = cost[static_cast<std::size_t>(best - 1)];
        const double c0 = cost[static_cast<std::size_t>(best)];
        const double cp = cost[static_cast<std::size_t>(best + 1)];
        const double den = cm - 2 * c0 + cp;
        if (den > 0) frac = std::clamp(0.5 * (cm - cp) / den, -0.5, 0.5);
      }
      const double L = static_cast<double>(best + lo) + frac;
      c.latency_s = L * period_s;
      c.latency_estimated = true;
      const double c_zero = cost[static_cast<std::size_t>(-lo)];
      c.latency_cost_ratio = c_zero > 0 ? cost[static_cast<std::size_t>(best)] / c_zero : 1.0;
      if (o.compensate) {
        f = shifted(f, L);
        if (w.cols() == n) w = shifted(w, L);
      }
    }
  }
  if (o.biases_at_rest) {
    const RestPhases r = rest_phases(qdd_md);
    c.leading_rest = r.leading;
    c.trailing_rest = r.trailing;
    // Leading block without its last samples (the latency shift reads ahead), trailing block's
    // second half.
    std::vector<Eigen::Index> idx;
    const auto lead_end = static_cast<Eigen::Index>(r.leading) - o.max_lag_samples - 2;
    for (Eigen::Index j = 0; j < lead_end && r.leading < static_cast<std::size_t>(n); ++j) idx.push_back(j);
    for (Eigen::Index j = n - static_cast<Eigen::Index>(r.trailing / 2); o.use_trailing_rest && j < n && r.trailing > 0; ++j)
      idx.push_back(j);
    if (idx.size() >= o.min_rest_samples) {
      Eigen::Vector3d gb = Eigen::Vector3d::Zero(), ab = Eigen::Vector3d::Zero();
      for (const Eigen::Index j : idx) {
        if (w.cols() == n) gb += w.col(j);
        const model::Matrix3d R = model::pose_WS(model, ws, q_l.col(j)).linear();
        ab += f.col(j) + R.transpose() * model::gravity_W();
      }
      c.rest_samples = idx.size();
      c.gyro_bias_S = gb / static_cast<double>(idx.size());
      c.accel_bias_S = ab / static_cast<double>(idx.size());
    }
  }
  return c;
}

}  // namespace ilcan::estimation
