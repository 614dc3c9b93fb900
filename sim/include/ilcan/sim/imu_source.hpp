// What the emulated end-effector IMU measures: a pluggable source of specific force and angular
// rate in the sensor frame S, and a constant (gravity-only by default) implementation.
// Specific force f_S = R_SW·(a_WS − g_W): an IMU at rest with its z axis up reads +9.80665 on z.
#pragma once

#include <array>
#include <cstdint>

namespace ilcan::sim {

//! A 3-vector [x, y, z].
using Vec3 = std::array<double, 3>;

//! Standard gravity [m/s^2].
inline constexpr double kStandardGravity = 9.80665;

//! The physics the IMU node samples. Called once per sample, noexcept, allocation-free.
class ImuSource {
 public:
  virtual ~ImuSource() = default;
  ImuSource() = default;
  ImuSource(const ImuSource&) = delete;
  ImuSource& operator=(const ImuSource&) = delete;

  //! Specific force f_S [m/s^2] and angular rate w_S [rad/s] of the sensor at t_ns [ns].
  virtual void sample(std::int64_t t_ns, Vec3& f_S, Vec3& w_S) noexcept = 0;
};

//! Constant readings: by default the sensor at rest, z up (f_S = [0, 0, g], w_S = 0).
class ConstantImuSource final : public ImuSource {
 public:
  explicit ConstantImuSource(Vec3 f_S = {0.0, 0.0, kStandardGravity}, Vec3 w_S = {0.0, 0.0, 0.0})
      : f_S_(f_S), w_S_(w_S) {}
  void sample(std::int64_t /*t_ns*/, Vec3& f_S, Vec3& w_S) noexcept override {
    f_S = f_S_;
    w_S = w_S_;
  }
  //! Changes the readings [m/s^2], [rad/s].
  void set(const Vec3& f_S, const Vec3& w_S) noexcept {
    f_S_ = f_S;
    w_S_ = w_S;
  }

 private:
  Vec3 f_S_;  //!< specific force [m/s^2]
  Vec3 w_S_;  //!< angular rate [rad/s]
};

}  // namespace ilcan::sim
