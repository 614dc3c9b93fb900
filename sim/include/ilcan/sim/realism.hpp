// How real the virtual robot is (issue 17): one preset names every effect the simulator adds to
// the nominal elastic-joint robot, and the numbers each effect uses.
//   ideal  the true robot is the nominal one up to the parameter mismatch (`--mismatch`): the
//          configuration's tool exactly, the URDF's kinematics, an ideal transmission (linear
//          spring, tanh Coulomb friction) and an ideal, synchronous IMU (its LSB quantization
//          stays); no process noise.
//   paper  the virtual robot of the study before issue 17, bit for bit: an unknown point payload
//          U(0, 1)·20 kg·s at E (a configured tool is carried exactly; the study leaves it out,
//          as it had none); white IMU noise and a constant bias; nothing else.
//   real   (the CLI's default) as a real arm: a tool known within a tolerance, joint origins off
//          by a fraction of a millimetre, backlash, hardening stiffness with hysteresis,
//          Stribeck friction with stiction, torque ripple, a torque disturbance, and an
//          ADIS16400 with its internal sampling, Bartlett FIR, latency, noise densities, bias
//          instability, scale-factor, cross-axis and mounting errors.
// Every number of `real` is in realism_preset() with its source (sources: README, section
// "How real the virtual robot is").
#pragma once

#include <string>
#include <string_view>
#include <vector>

namespace ilcan::sim {

enum class Realism { kIdeal, kPaper, kReal };

//! "ideal", "paper" or "real". @throws std::invalid_argument naming the value and the choices.
[[nodiscard]] Realism parse_realism(const std::string& name);
[[nodiscard]] const char* to_string(Realism r) noexcept;

//! The tool: how the true one differs from the configuration's nominal one (each bound times
//! the mismatch scale s), and today's unknown payload of `paper`.
struct ToolRealism {
  bool use_config_tool = true;       //!< false: the configuration's tool is not carried
  //! The study leaves the configuration's tool out of the nominal model and the true robot
  //! (paper: the study before issue 17 had none).
  bool study_without_config_tool = false;
  double unknown_payload_kg = 0.0;   //!< point mass U(0, 1)·this·s at E, unknown to the model
  double mass_tolerance = 0.0;       //!< true mass = nominal·(1 + U(−1, 1)·this·s) [1]
  double com_tolerance_m = 0.0;      //!< each coordinate of the centre of mass ± this·s [m]
  double inertia_tolerance = 0.0;    //!< each principal moment ·(1 + U(−1, 1)·this·s) [1]
};

//! The transmission of each joint (plant.hpp, TransmissionParams); fractions are of each
//! joint's rated torque (motor side, the configuration's rated_torque_Nm) or, on the load
//! side, of the rated load torque N·rated.
struct TransmissionRealism {
  double backlash_arcmin = 0.0;          //!< total play 2b, load side [arcmin]
  double hardening = 0.0;                //!< α of τ_s = K e (1 + α((e/e_r)² − 1)), < 1 [1]
  double hysteresis_fraction = 0.0;      //!< Dahl loop half-height H / (N·rated) [1]
  double stiction_ratio = 1.0;           //!< breakaway F_s / Coulomb F_c [1] (1: none)
  double stribeck_velocity_rad_s = 0.0;  //!< load-side Stribeck speed v_s [rad/s]
  double ripple_fraction = 0.0;          //!< torque ripple amplitude / rated, motor side [1]
  double ripple_per_rev = 0.0;           //!< ripple periods per motor revolution [1]
  double disturbance_fraction = 0.0;     //!< process-noise torque rms / rated, motor side [1]
  double disturbance_bandwidth_hz = 0.0; //!< its first-order bandwidth [Hz]
};

//! The IMU's signal chain (sensors.hpp, ImuPipeline). Noise densities are one-sided.
struct ImuRealism {
  bool pipeline = false;              //!< false: today's synchronous white-noise model
  double sample_rate_hz = 0.0;        //!< internal sampling [Hz]
  int average_taps = 1;               //!< N_B of each of the two cascaded averages [1]
  double latency_s = 0.0;             //!< transport: sample to the node's register read [s]
  double accel_density = 0.0;         //!< accelerometer noise density [m/s^2/√Hz]
  double gyro_density = 0.0;          //!< gyroscope noise density [rad/s/√Hz]
  double accel_bias_instability = 0.0;  //!< in-run bias stability, 1σ [m/s^2]
  double gyro_bias_instability = 0.0;   //!< [rad/s]
  double bias_correlation_s = 0.0;    //!< Gauss–Markov correlation time of the in-run bias [s]
  double accel_scale_error = 0.0;     //!< scale factor U(−1, 1)·this per axis [1]
  double gyro_scale_error = 0.0;
  double accel_cross_axis_rad = 0.0;  //!< axis-to-axis misalignment, each off-diagonal U(±this)
  double gyro_cross_axis_rad = 0.0;
  double mounting_rad = 0.0;          //!< sensor frame on the tool: roll, pitch, yaw U(±this)
};

struct RealismOptions {
  Realism level = Realism::kPaper;
  ToolRealism tool;
  TransmissionRealism transmission;
  ImuRealism imu;
  bool ideal_imu_noise = false;       //!< true: no IMU noise or bias at all (ideal)
  double kinematic_error_m = 0.0;     //!< each joint origin coordinate ± this·s [m]
};

//! The numbers of a preset.
[[nodiscard]] RealismOptions realism_preset(Realism r);

//! The delay of an IMU chain from its sample to the node's register read, as the integrator
//! knows it from the node's configuration and the datasheet — not a seeded draw: the Bartlett
//! FIR's group delay (N_B − 1)/f_s (two cascaded N_B-tap averages), the internal sampling's
//! mean age 1/(2 f_s) at the read, and the transport latency (a fixed property of the node,
//! measured once on the bench) [s]. 0 without the chain (the synchronous IMU).
[[nodiscard]] double imu_configured_delay_s(const ImuRealism& imu) noexcept;

//! The effects of a preset that can be switched off one at a time (`--realism-off`), in the
//! order the README lists them:
//!   tool          the true tool differs from the configured one (tolerances to 0)
//!   payload       `paper`'s unknown point payload at E
//!   kinematics    the joint origins of the true robot are off (kinematic_error_m to 0)
//!   backlash, hardening, hysteresis, stiction (with Stribeck), ripple, disturbance
//!                 the transmission's effects, each alone
//!   imu-filter    the Bartlett FIR (1 tap; the 819.2 SPS sampling stays while another IMU
//!                 effect of the chain is on)
//!   imu-latency   the transport latency
//!   imu-noise     noise densities, in-run and constant biases (no IMU noise at all)
//!   imu-scale     scale-factor and cross-axis errors
//!   imu-mounting  the misalignment of the sensor frame on the tool
//! When every effect of the IMU chain is off the IMU is the ideal synchronous one; `real` with
//! every effect off is `ideal`.
[[nodiscard]] const std::vector<std::string_view>& realism_effects() noexcept;

//! Switches the named effects off in o. An empty list changes nothing.
//! @throws std::invalid_argument for a name that is not in realism_effects(), naming it and
//!         listing the valid ones.
void switch_off(RealismOptions& o, const std::vector<std::string>& effects);

//! Every effect of realism_effects() except the named ones (`--realism-only`).
//! @throws std::invalid_argument as switch_off.
[[nodiscard]] std::vector<std::string> all_effects_but(const std::vector<std::string>& kept);

//! The preset r with the named effects off.
[[nodiscard]] RealismOptions realism_preset(Realism r, const std::vector<std::string>& off);

}  // namespace ilcan::sim
