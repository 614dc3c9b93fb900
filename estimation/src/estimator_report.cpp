// JSON diagnostics of one estimate. See estimator_report.hpp.
#include "ilcan/estimation/estimator_report.hpp"

#include <charconv>
#include <cmath>
#include <limits>
#include <string>

namespace ilcan::estimation {
namespace {

void num(std::string& s, double v) {
  if (!std::isfinite(v)) {
    s += "null";
    return;
  }
  char buf[40];
  const auto r = std::to_chars(buf, buf + sizeof buf, v, std::chars_format::general, 10);
  s.append(buf, r.ptr);
}

template <class Vec>
void vec(std::string& s, const Vec& v) {
  s += '[';
  for (Eigen::Index i = 0; i < v.size(); ++i) {
    if (i) s += ", ";
    num(s, v(i));
  }
  s += ']';
}

void mat2(std::string& s, const Eigen::Matrix2d& m) {
  s += '[';
  vec(s, Eigen::Vector2d(m.row(0).transpose()));
  s += ", ";
  vec(s, Eigen::Vector2d(m.row(1).transpose()));
  s += ']';
}

void key(std::string& s, const char* k) {
  s += '"';
  s += k;
  s += "\": ";
}

const char* model_name(KkfModel m) {
  switch (m) {
    case KkfModel::kWhite: return "white";
    case KkfModel::kColouredError: return "coloured_error";
    case KkfModel::kKnownSources: return "known_sources";
  }
  return "?";
}

}  // namespace

std::string estimator_report_json(const EstimatorResult& r, const EstimatorOptions& o,
                                  bool with_timing) {
  std::string s = "{";
  key(s, "kkf_model");
  s += '"';
  s += model_name(o.kkf_model);
  s += "\", ";
  key(s, "em_max_iterations");
  num(s, o.em.max_iterations);
  s += ", ";
  key(s, "em_tolerance_per_sample");
  num(s, o.em.tolerance_per_sample);
  s += ", ";
  key(s, "gyroscope_in_idk");
  s += o.idk.use_gyroscope ? "true" : "false";
  s += ", ";
  key(s, "imu");
  s += '{';
  key(s, "known_delay_ms");
  num(s, 1e3 * r.imu_known_delay_s);
  s += ", ";
  key(s, "latency_ms");
  num(s, r.imu.latency_estimated ? 1e3 * r.imu.latency_s : std::numeric_limits<double>::quiet_NaN());
  s += ", ";
  key(s, "latency_compensated");
  s += r.imu.compensated ? "true" : "false";
  s += ", ";
  key(s, "latency_cost_ratio");
  num(s, r.imu.latency_cost_ratio);
  s += ", ";
  key(s, "rest_biases_removed");
  s += r.imu.biases_removed ? "true" : "false";
  s += ", ";
  key(s, "rest_samples");
  num(s, static_cast<double>(r.imu.rest_samples));
  s += ", ";
  key(s, "rest_gyro_bias_rad_s");
  vec(s, r.imu.gyro_bias_S);
  s += ", ";
  key(s, "rest_accel_bias_mps2");
  vec(s, r.imu.accel_bias_S);
  s += ", ";
  key(s, "fitted_accel_bias_mps2");
  vec(s, r.accel_bias_S);
  s += ", ";
  key(s, "fitted_gyro_bias_rad_s");
  vec(s, r.gyro_bias_S);
  s += "}, ";
  key(s, "idk_max_condition");
  num(s, r.max_condition_number);
  s += ", ";
  key(s, "idk_damped_samples");
  num(s, static_cast<double>(r.damped_samples));
  s += ", ";
  if (with_timing) {  // wall time: not in results.json, which the same seed reproduces exactly
    key(s, "time_ms");
    num(s, 1e3 * r.total_s);
    s += ", ";
  }
  key(s, "joints");
  s += '[';
  for (std::size_t i = 0; i < r.fit.size(); ++i) {
    const JointFit& f = r.fit[i];
    if (i) s += ", ";
    s += '{';
    key(s, "joint");
    num(s, static_cast<double>(i + 1));
    s += ", ";
    key(s, "em_iterations");
    num(s, f.em_iterations);
    s += ", ";
    key(s, "converged");
    s += f.converged ? "true" : "false";
    s += ", ";
    key(s, "log_likelihood");
    num(s, f.log_likelihood);
    s += ", ";
    key(s, "R_rad2");
    num(s, f.R);
    s += ", ";
    key(s, "Q");
    mat2(s, f.Q);
    s += ", ";
    key(s, "x1");
    vec(s, f.x1);
    s += ", ";
    key(s, "P1");
    mat2(s, f.P1);
    s += ", ";
    key(s, "acceleration_noise_std_rad_s2");
    num(s, f.acceleration_noise_std);
    s += ", ";
    key(s, "coloured_error_std_rad");
    num(s, f.coloured_error_std_rad);
    s += ", ";
    key(s, "input_bias_rad_s2");
    num(s, f.input_bias);
    s += ", ";
    key(s, "compliance_theta");
    num(s, f.compliance_correction);
    s += ", ";
    key(s, "motor_inertia_phi");
    num(s, f.motor_inertia_term);
    s += ", ";
    key(s, "coulomb_phi");
    num(s, f.coulomb_term);
    s += ", ";
    key(s, "accel_observability");
    num(s, r.accel_observability(static_cast<Eigen::Index>(i)));
    s += ", ";
    key(s, "compliance_rejected");
    s += f.compliance_rejected ? "true" : "false";
    s += ", ";
    key(s, "fit_residual_rad");
    num(s, f.fit_residual_rad);
    s += ", ";
    key(s, "gyro_idk");
    s += f.gyro_idk ? "true" : "false";
    s += '}';
  }
  s += "]}";
  return s;
}

}  // namespace ilcan::estimation
