// The realism presets (realism.hpp) and where each number of `real` comes from.
#include "ilcan/sim/realism.hpp"

#include <algorithm>
#include <numbers>
#include <stdexcept>

#include "ilcan/sim/imu_source.hpp"

namespace ilcan::sim {

Realism parse_realism(const std::string& name) {
  if (name == "ideal") return Realism::kIdeal;
  if (name == "paper") return Realism::kPaper;
  if (name == "real") return Realism::kReal;
  throw std::invalid_argument("realism: expected ideal, paper or real, found '" + name + "'");
}

const char* to_string(Realism r) noexcept {
  switch (r) {
    case Realism::kIdeal: return "ideal";
    case Realism::kPaper: return "paper";
    case Realism::kReal: return "real";
  }
  return "?";
}

RealismOptions realism_preset(Realism r) {
  RealismOptions o;
  o.level = r;
  switch (r) {
    case Realism::kIdeal:
      o.tool.use_config_tool = true;  // the tool exactly as configured
      o.ideal_imu_noise = true;
      return o;
    case Realism::kPaper:
      // The study before issue 17: U(0, 1)·20 kg·s at E, unknown to the model; a configured
      // tool is carried exactly (the study leaves it out of the configuration for `paper`).
      o.tool.use_config_tool = true;
      o.tool.unknown_payload_kg = 20.0;
      o.tool.study_without_config_tool = true;
      return o;
    case Realism::kReal:
      break;
  }
  constexpr double kDeg = std::numbers::pi / 180.0;
  constexpr double kMg = 1e-3 * kStandardGravity;
  // Tool: the stated tolerance (a tool weighed and its centre of mass taken from its
  // drawing): ±20 % mass and inertia, ±2 cm centre of mass per coordinate, times --mismatch.
  o.tool.use_config_tool = true;
  o.tool.mass_tolerance = 0.20;
  o.tool.com_tolerance_m = 0.02;
  o.tool.inertia_tolerance = 0.20;
  // Kinematics: each coordinate of each joint origin ±0.3 mm (machining and assembly of a
  // serial arm; calibrated arms are specified to ~0.1 mm of absolute accuracy, uncalibrated
  // ones to about a millimetre). ASSUMED within the "fraction of a millimetre".
  o.kinematic_error_m = 0.3e-3;
  // Transmission. ASSUMED, no datasheet of this robot's reducers is public: backlash 2 arcmin
  // total (the "a few arcmin"; RV/cycloid reducers of such arms specify lost motion of
  // about 1 arcmin); hardening α = 0.15 (tangent 0.85 K at zero torque, 1.3 K at rated, secant
  // K at rated: the piecewise stiffness of harmonic-drive catalogues rises by 1.5–3× from low
  // to rated torque, taken milder here); Dahl hysteresis ±2 % of rated load torque; breakaway 1.5× Coulomb below
  // a Stribeck speed of 0.02 rad/s load side (ratios 1.2–2 are typical of gear friction,
  // Armstrong-Hélouvry 1994); ripple 1 % of rated motor torque at 6 periods per motor
  // revolution (cogging of a PMSM); process noise 0.5 % of rated motor torque rms, 20 Hz wide.
  o.transmission.backlash_arcmin = 2.0;
  o.transmission.hardening = 0.15;
  o.transmission.hysteresis_fraction = 0.02;
  o.transmission.stiction_ratio = 1.5;
  o.transmission.stribeck_velocity_rad_s = 0.02;
  o.transmission.ripple_fraction = 0.01;
  o.transmission.ripple_per_rev = 6.0;
  o.transmission.disturbance_fraction = 0.005;
  o.transmission.disturbance_bandwidth_hz = 20.0;
  // IMU: ADIS16400. Values quoted on Analog Devices' EngineerZone for the ADIS1640x family
  // (threads on the ADIS16405/16407 data sheets, see the README): gyroscope noise density
  // 0.05 °/s/√Hz, in-run bias stability 0.007 °/s, accelerometer noise density 0.5 mg/√Hz,
  // 330 Hz bandwidth. From the ADIS16400 data sheet (Rev. B, table 1 and the SENS_AVG/SMPL_PRD
  // register descriptions) as recalled, NOT checked against a retrieved copy here: internal
  // sample rate 819.2 SPS; Bartlett-window FIR = two cascaded N_B-tap averages, N_B = 2^M,
  // SENS_AVG default M = 2 (N_B = 4); accelerometer in-run bias stability 0.2 mg; axis-to-axis
  // misalignment ±0.05° (gyroscope), ±0.2° (accelerometer); axis-to-frame ±0.5°; sensitivity
  // repeatability ±1 %. ASSUMED: transport latency 0.5 ms (the node's SPI burst read and
  // processing before the SYNC's TPDO), bias correlation time 100 s.
  o.imu.pipeline = true;
  o.imu.sample_rate_hz = 819.2;
  o.imu.average_taps = 4;
  o.imu.latency_s = 0.5e-3;
  o.imu.accel_density = 0.5 * kMg;
  o.imu.gyro_density = 0.05 * kDeg;
  o.imu.accel_bias_instability = 0.2 * kMg;
  o.imu.gyro_bias_instability = 0.007 * kDeg;
  o.imu.bias_correlation_s = 100.0;
  o.imu.accel_scale_error = 0.01;
  o.imu.gyro_scale_error = 0.01;
  o.imu.accel_cross_axis_rad = 0.2 * kDeg;
  o.imu.gyro_cross_axis_rad = 0.05 * kDeg;
  o.imu.mounting_rad = 0.5 * kDeg;
  return o;
}

double imu_configured_delay_s(const ImuRealism& imu) noexcept {
  if (!imu.pipeline || !(imu.sample_rate_hz > 0)) return 0.0;
  return (static_cast<double>(imu.average_taps - 1) + 0.5) / imu.sample_rate_hz + imu.latency_s;
}

const std::vector<std::string_view>& realism_effects() noexcept {
  static const std::vector<std::string_view> names{
      "tool",     "payload",    "kinematics", "backlash",    "hardening",
      "hysteresis", "stiction", "ripple",     "disturbance", "imu-filter",
      "imu-latency", "imu-noise", "imu-scale", "imu-mounting"};
  return names;
}

namespace {

void check_effect(const std::string& name) {
  const auto& all = realism_effects();
  if (std::find(all.begin(), all.end(), name) != all.end()) return;
  std::string list;
  for (const std::string_view n : all) list += (list.empty() ? "" : ", ") + std::string(n);
  throw std::invalid_argument("realism: unknown effect '" + name + "'; expected one of " + list);
}

}  // namespace

void switch_off(RealismOptions& o, const std::vector<std::string>& effects) {
  for (const std::string& e : effects) check_effect(e);
  const auto off = [&](std::string_view n) {
    return std::find(effects.begin(), effects.end(), n) != effects.end();
  };
  if (off("tool")) {
    o.tool.mass_tolerance = 0;
    o.tool.com_tolerance_m = 0;
    o.tool.inertia_tolerance = 0;
  }
  if (off("payload")) o.tool.unknown_payload_kg = 0;
  if (off("kinematics")) o.kinematic_error_m = 0;
  TransmissionRealism& t = o.transmission;
  if (off("backlash")) t.backlash_arcmin = 0;
  if (off("hardening")) t.hardening = 0;
  if (off("hysteresis")) t.hysteresis_fraction = 0;
  if (off("stiction")) t.stiction_ratio = 1.0;  // Stribeck speed kept: it is only a shape
  if (off("ripple")) t.ripple_fraction = 0;
  if (off("disturbance")) t.disturbance_fraction = 0;
  ImuRealism& i = o.imu;
  if (off("imu-filter")) i.average_taps = 1;
  if (off("imu-latency")) i.latency_s = 0;
  if (off("imu-noise")) {
    i.accel_density = i.gyro_density = 0;
    i.accel_bias_instability = i.gyro_bias_instability = 0;
    o.ideal_imu_noise = true;  // and no constant bias (ImuNoise::none())
  }
  if (off("imu-scale")) {
    i.accel_scale_error = i.gyro_scale_error = 0;
    i.accel_cross_axis_rad = i.gyro_cross_axis_rad = 0;
  }
  if (off("imu-mounting")) i.mounting_rad = 0;
  if (i.pipeline && i.average_taps == 1 && i.latency_s == 0 && o.ideal_imu_noise &&
      i.accel_scale_error == 0 && i.gyro_scale_error == 0 && i.accel_cross_axis_rad == 0 &&
      i.gyro_cross_axis_rad == 0 && i.mounting_rad == 0)
    i.pipeline = false;  // nothing left of the chain: the synchronous IMU of `ideal`
}

std::vector<std::string> all_effects_but(const std::vector<std::string>& kept) {
  for (const std::string& e : kept) check_effect(e);
  std::vector<std::string> off;
  for (const std::string_view n : realism_effects())
    if (std::find(kept.begin(), kept.end(), n) == kept.end()) off.emplace_back(n);
  return off;
}

RealismOptions realism_preset(Realism r, const std::vector<std::string>& off) {
  RealismOptions o = realism_preset(r);
  switch_off(o, off);
  return o;
}

}  // namespace ilcan::sim
