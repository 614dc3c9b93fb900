// Sensor models of the virtual robot built on the plant's ideal signals: the end-effector IMU
// (eq. 41 in its own frame S, gravity included) with the noise and bias of an ADIS16400-class
// sensor, and the ground-truth TCP tracker (a CompuGauge-like 3-D position tracker). Encoder
// quantization and the torque actual are the drive emulator's (0x6064 = round(q·cpr/2π)); the
// IMU's LSB quantization and saturation are the IMU node's (imu_node.hpp).
//
// Noise figures (../shared/reference/facts.md, ADIS1640x family; the gyro and bias values are
// assumed): accelerometer white noise 9 mg rms per sample (unfiltered output at 330 Hz
// bandwidth), constant bias per axis U(−20, 20) mg; gyroscope white noise 0.5 °/s rms, bias
// U(−0.2, 0.2) °/s. Tracker: resolution 0.01 mm, white noise 0.01 mm rms per axis (its
// repeatability is 0.02 mm). Draws use mt19937_64 bits with a Box–Muller transform of our own
// (no std:: distributions), so a seed gives the same readings on every platform.
//
// Cyclic calls are noexcept and allocation-free; the tracker's storage is reserved up front.
#pragma once

#include <cstddef>
#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "ilcan/model/types.hpp"
#include "ilcan/sim/imu_source.hpp"

namespace ilcan::sim {

class ElasticPlant;

//! Seeded Gaussian draws, platform-independent.
class GaussianSource {
 public:
  explicit GaussianSource(std::uint64_t seed) noexcept : g_(seed) {}
  //! Uniform in [0, 1) from the top 53 bits.
  [[nodiscard]] double uniform() noexcept { return static_cast<double>(g_() >> 11) * 0x1.0p-53; }
  //! Standard normal N(0, 1) (Box–Muller, both values used).
  [[nodiscard]] double normal() noexcept;

 private:
  std::mt19937_64 g_;
  double spare_ = 0.0;
  bool has_spare_ = false;
};

//! Noise and bias of the IMU; zero everything for an ideal sensor.
struct ImuNoise {
  double accel_noise_mps2 = 9.0e-3 * kStandardGravity;  //!< white noise, rms per sample [m/s^2]
  double accel_bias_mps2 = 20.0e-3 * kStandardGravity;  //!< bias bound per axis [m/s^2]
  double gyro_noise_rad_s = 0.5 * 0.017453292519943295;  //!< white noise, rms [rad/s]
  double gyro_bias_rad_s = 0.2 * 0.017453292519943295;   //!< bias bound per axis [rad/s]
  //! The ideal sensor (no noise, no bias): the quantization of the node remains.
  [[nodiscard]] static ImuNoise none() noexcept { return {0.0, 0.0, 0.0, 0.0}; }
};

//! The IMU node's physics: the plant's specific force and angular rate in S plus bias and noise.
class PlantImuSource final : public ImuSource {
 public:
  //! The plant must outlive the source. The biases are drawn here from the seed.
  PlantImuSource(ElasticPlant& plant, const ImuNoise& noise, std::uint64_t seed) noexcept;
  void sample(std::int64_t t_ns, Vec3& f_S, Vec3& w_S) noexcept override;

  [[nodiscard]] const Vec3& accel_bias() const noexcept { return accel_bias_; }  //!< [m/s^2]
  [[nodiscard]] const Vec3& gyro_bias() const noexcept { return gyro_bias_; }    //!< [rad/s]

 private:
  ElasticPlant* plant_;
  ImuNoise noise_;
  GaussianSource rng_;
  Vec3 accel_bias_{};
  Vec3 gyro_bias_{};
};

//! Tracker settings.
struct TrackerOptions {
  double resolution_m = 1.0e-5;  //!< quantization step [m] (0.01 mm)
  double noise_m = 1.0e-5;       //!< white noise rms per axis [m]
  std::size_t capacity = 0;      //!< samples reserved up front (more are counted as dropped)
};

//! One tracker reading.
struct TrackerSample {
  double t_s = 0;                  //!< time [s] since the plant started
  model::Vector3d p_WE{0, 0, 0};   //!< measured TCP position in W [m]
};

//! The ground-truth TCP tracker: records the plant's TCP position, quantized and noisy. Its
//! output is a CSV of its own (never the bus), as the paper's CompuGauge.
class TcpTracker {
 public:
  //! @throws std::invalid_argument for a negative resolution or noise.
  TcpTracker(const TrackerOptions& options, std::uint64_t seed);

  //! Records the plant's TCP now. noexcept, no allocation (beyond capacity: counted, dropped).
  void record(ElasticPlant& plant) noexcept;

  [[nodiscard]] const std::vector<TrackerSample>& samples() const noexcept { return samples_; }
  [[nodiscard]] std::size_t dropped() const noexcept { return dropped_; }
  void clear() noexcept {
    samples_.clear();
    dropped_ = 0;
  }

 private:
  TrackerOptions options_;
  GaussianSource rng_;
  std::vector<TrackerSample> samples_;
  std::size_t dropped_ = 0;
};

//! Writes tracker samples as CSV `t_s,x_m,y_m,z_m` (header line first), atomically (temporary
//! file, fsync, rename). @throws std::runtime_error naming the path and the failed call.
void write_tracker_csv(const std::string& path, const std::vector<TrackerSample>& samples);

//! Reads a tracker CSV written by write_tracker_csv. @throws std::runtime_error with path:line.
[[nodiscard]] std::vector<TrackerSample> read_tracker_csv(const std::string& path);
//! The same for CSV text; `source` names it in messages.
[[nodiscard]] std::vector<TrackerSample> parse_tracker_csv(const std::string& text,
                                                           const std::string& source);

}  // namespace ilcan::sim
