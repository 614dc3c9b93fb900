// IMU calibration from the run's own trace (issue 19; DEVIATION, beyond the paper, switched
// by EstimatorOptions::calibrate_imu and estimate_imu_latency):
//
// Rest phases: the samples at both ends of the run where the desired motor acceleration is
// zero for every joint (the table's hold before and after the motion; of the trailing block
// only its second half, after the stop's vibration has decayed). There the gyroscope reads its
// bias, b_ω = mean w_S, and the accelerometer f_S = R_WSᵀ(p̈_WS − g_W) + b_S with p̈_WS = 0, so
// b_S = mean (f_S + R_WS(q̂_l^o)ᵀ g_W) with R_WS from the rough estimate. The accelerometer bias
// so absorbs the rough estimate's orientation error at rest, which is what eq. (41) needs to
// give p̈_WS = 0 there.
//
// Latency: the IMU's samples may reach the trace later than the encoders' (filter group delay,
// its own sampling, the bus). The latency L is the shift that best aligns the measured specific
// force with the one predicted from the motor side (eq. 41 with the rough estimates q̂_l^o,
// their Euler velocity and second difference): L = argmin over whole samples in
// [−max_lead, max_lag] of Σ_j ‖f_S(j + L) − f̂_S(j)‖² (the cross-correlation peak of the two,
// with their energies), refined to a fraction of a sample by a parabola through the minimum
// and its neighbours. Compensation reads f_S and w_S at j + L by linear interpolation (the
// last samples hold the last value). L > 0: the IMU is late.
#pragma once

#include <cstddef>

#include <Eigen/Core>

#include "ilcan/model/joint_trajectory.hpp"
#include "ilcan/model/robot_model.hpp"
#include "ilcan/model/types.hpp"

namespace ilcan::estimation {

//! Options of the calibration.
struct ImuCalibrationOptions {
  bool biases_at_rest = true;   //!< estimate b_ω, b_S on the rest phases (and remove them)
  bool latency = true;          //!< estimate the latency
  bool compensate = true;       //!< and read the IMU that much later before the rest biases
  int max_lag_samples = 20;     //!< latest IMU considered [samples]
  int max_lead_samples = 5;     //!< earliest IMU considered [samples]
  std::size_t min_rest_samples = 20;  //!< fewer rest samples: no bias estimate
  //! Also the trailing block. Off: on the study runs the gyro mean there was up to 0.09 rad/s
  //! (the robot still settling), 25× the gyro bias.
  bool use_trailing_rest = false;
  //! h: both specific forces are low-passed (a centred 2h+1 moving average, twice) before the
  //! alignment, so the elastic modes the rough estimate gets wrong do not pull the lag [samples].
  long low_pass_half_width = 40;
};

//! What the calibration found.
struct ImuCalibration {
  double latency_s = 0;                    //!< L [s] (compensated when estimated)
  bool latency_estimated = false;          //!< the latency search ran
  bool compensated = false;                //!< the IMU was read latency_s later
  bool biases_removed = false;             //!< the rest biases were subtracted
  double latency_cost_ratio = 1;           //!< cost at L / cost at 0 [-] (≤ 1)
  Eigen::Vector3d gyro_bias_S{Eigen::Vector3d::Zero()};   //!< b_ω [rad/s]
  Eigen::Vector3d accel_bias_S{Eigen::Vector3d::Zero()};  //!< b_S [m/s²]
  std::size_t rest_samples = 0;            //!< samples used for the biases
  std::size_t leading_rest = 0;            //!< rest samples at the start of the run
  std::size_t trailing_rest = 0;           //!< rest samples at its end
};

//! Leading and trailing blocks of samples where every joint's qdd_md is exactly 0.
struct RestPhases {
  std::size_t leading = 0;
  std::size_t trailing = 0;
};
[[nodiscard]] RestPhases rest_phases(const model::JointSeries& qdd_md);

//! Estimates latency and biases (file comment) from the rough estimates q_l, qd_l [rad, rad/s]
//! and the IMU series, all on one grid of M samples; `w_S` may be empty.
[[nodiscard]] ImuCalibration calibrate_imu(const model::RobotModel& model,
                                           model::ModelWorkspace& ws, double period_s,
                                           const model::JointSeries& q_l,
                                           const model::JointSeries& qd_l,
                                           const model::JointSeries& qdd_md,
                                           const model::PointSeries& f_S,
                                           const model::PointSeries& w_S,
                                           const ImuCalibrationOptions& options = {});

//! x read at j + shift (linear interpolation; beyond the ends: the end value) [samples].
[[nodiscard]] model::PointSeries shifted(const model::PointSeries& x, double shift_samples);

}  // namespace ilcan::estimation
