// IMU and tracker sensor models (sensors.hpp).
#include "ilcan/sim/sensors.hpp"

#include <charconv>
#include <cmath>
#include <fstream>
#include <numbers>
#include <sstream>
#include <stdexcept>

#include "ilcan/io/atomic_file.hpp"
#include "ilcan/io/read_file.hpp"
#include "ilcan/sim/plant.hpp"

namespace ilcan::sim {

double GaussianSource::normal() noexcept {
  if (has_spare_) {
    has_spare_ = false;
    return spare_;
  }
  double u1 = uniform();
  while (u1 <= 0.0) u1 = uniform();
  const double u2 = uniform();
  const double r = std::sqrt(-2.0 * std::log(u1));
  const double a = 2.0 * std::numbers::pi * u2;
  spare_ = r * std::sin(a);
  has_spare_ = true;
  return r * std::cos(a);
}

PlantImuSource::PlantImuSource(ElasticPlant& plant, const ImuNoise& noise,
                               std::uint64_t seed) noexcept
    : plant_(&plant), noise_(noise), rng_(seed) {
  for (double& b : accel_bias_) b = (2.0 * rng_.uniform() - 1.0) * noise_.accel_bias_mps2;
  for (double& b : gyro_bias_) b = (2.0 * rng_.uniform() - 1.0) * noise_.gyro_bias_rad_s;
}

void PlantImuSource::sample(std::int64_t /*t_ns*/, Vec3& f_S, Vec3& w_S) noexcept {
  const model::Vector3d f = plant_->imu_specific_force_S();
  const model::Vector3d w = plant_->imu_angular_velocity_S();
  for (int a = 0; a < 3; ++a) {
    const auto i = static_cast<std::size_t>(a);
    f_S[i] = f(a) + accel_bias_[i] + noise_.accel_noise_mps2 * rng_.normal();
    w_S[i] = w(a) + gyro_bias_[i] + noise_.gyro_noise_rad_s * rng_.normal();
  }
}

TcpTracker::TcpTracker(const TrackerOptions& options, std::uint64_t seed)
    : options_(options), rng_(seed) {
  if (!(options.resolution_m >= 0) || !(options.noise_m >= 0))
    throw std::invalid_argument("tracker: resolution and noise must be >= 0 m");
  samples_.reserve(options.capacity);
}

void TcpTracker::record(ElasticPlant& plant) noexcept {
  if (samples_.size() >= samples_.capacity()) {
    ++dropped_;
    return;
  }
  const model::Vector3d p = plant.tcp_pose_WE().translation();
  TrackerSample s;
  s.t_s = plant.time_s();
  for (int a = 0; a < 3; ++a) {
    double v = p(a) + options_.noise_m * rng_.normal();
    if (options_.resolution_m > 0) v = std::round(v / options_.resolution_m) * options_.resolution_m;
    s.p_WE(a) = v;
  }
  samples_.push_back(s);  // within capacity: no allocation
}

namespace {

void put(std::string& s, double v) {
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  s.append(buf, r.ptr);
}

}  // namespace

void write_tracker_csv(const std::string& path, const std::vector<TrackerSample>& samples) {
  std::string b = "t_s,x_m,y_m,z_m\n";
  b.reserve(samples.size() * 48 + 32);
  for (const TrackerSample& s : samples) {
    put(b, s.t_s);
    for (int a = 0; a < 3; ++a) {
      b += ',';
      put(b, s.p_WE(a));
    }
    b += '\n';
  }
  io::write_file_atomically(path, b);
}

std::vector<TrackerSample> read_tracker_csv(const std::string& path) {
  return parse_tracker_csv(io::read_file(path, io::kMaxDataFile, "tracker CSV"), path);
}

std::vector<TrackerSample> parse_tracker_csv(const std::string& text, const std::string& path) {
  std::istringstream in(text);
  std::string line;
  const auto strip_cr = [](std::string& l) {
    if (!l.empty() && l.back() == '\r') l.pop_back();
  };
  if (!std::getline(in, line)) throw std::runtime_error(path + ":1: empty; expected the header 't_s,x_m,y_m,z_m'");
  strip_cr(line);
  if (line != "t_s,x_m,y_m,z_m")
    throw std::runtime_error(path + ":1: expected the header 't_s,x_m,y_m,z_m', found '" +
                             line.substr(0, 80) + "'");
  // A tracker measures a robot's tool: finite positions within kMaxPosition_m of the base, and
  // times that are finite and strictly increasing. Anything else is not a measurement.
  constexpr double kMaxPosition_m = 100.0;
  std::vector<TrackerSample> out;
  int n = 1;
  while (std::getline(in, line)) {
    ++n;
    strip_cr(line);
    if (line.empty()) continue;
    const std::string where = path + ":" + std::to_string(n) + ": ";
    const auto bad = [&](const std::string& what) {
      return std::runtime_error(where + what + ", found '" + line.substr(0, 120) + "'");
    };
    double v[4];
    const char* p = line.data();
    const char* end = line.data() + line.size();
    for (int k = 0; k < 4; ++k) {
      const auto r = std::from_chars(p, end, v[k]);
      if (r.ec != std::errc() || (k < 3 && (r.ptr == end || *r.ptr != ',')) ||
          (k == 3 && r.ptr != end))
        throw bad("expected exactly 4 comma-separated numbers t_s,x_m,y_m,z_m");
      if (!std::isfinite(v[k])) throw bad("expected finite numbers (no NaN or inf)");
      p = r.ptr + 1;
    }
    for (int k = 1; k < 4; ++k)
      if (std::abs(v[k]) > kMaxPosition_m)
        throw bad("expected positions within " + std::to_string(kMaxPosition_m).substr(0, 5) +
                  " m of the base");
    if (v[0] < 0 || (!out.empty() && !(v[0] > out.back().t_s)))
      throw bad("expected times >= 0 s, each later than the one before");
    out.push_back({v[0], {v[1], v[2], v[3]}});
  }
  return out;
}

}  // namespace ilcan::sim
