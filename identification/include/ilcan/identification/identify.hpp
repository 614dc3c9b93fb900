// Least-squares identification from one run's trace (issue 18; the paper's nominal model came
// from such identifications): only the motor positions and torques the drives report, never
// the simulator's truth.
//
// Model (eq. 1 with the joint taken rigid, q_l = q_m/N − δ): per joint i
//   τ_m,i = M_m,i q̈_m,i + D_m,i q̇_m,i + F_mc,i s(q̇_m,i)
//           + (1/N_i) [τ_rb,i(q_l, q̇_l, q̈_l) + Y_i(q_l, q̇_l, q̈_l) π + D_l,i q̇_l,i + F_lc,i s(q̇_l,i)]
// with τ_rb the nominal rigid body of the URDF (dynamics.hpp), Y π the tool carried by E
// (tool_regressor.hpp), s the smoothed sign of the feedforward (tanh(v/v_s)), D_l, F_lc the
// configured load-side friction (not separable from the motor side's on a rigid joint: the
// motor-side values absorb any error of theirs), and δ = K_J⁻¹ (G(q_l) + Y(q_l, 0, 0) π) the
// static deflection of the springs under gravity, from the previous pass's model. Unknowns θ = (π, M_m, D_m, F_mc):
// 10 + 3·6 = 28.
//
// Signals: the longest stretch of samples in which every drive reports operation enabled and
// no frame is missing; q_m and the torque acting over each sample (torque actual of the next
// sample, which the drive reports as applied; else the target torque) low-passed by the same
// zero-phase Butterworth (cut-off IdentifyOptions::cutoff_hz, default half the lowest
// anti-resonance, where the joints move rigidly), derivatives by central differences, and the
// filters' edge transients cropped.
//
// Estimate: each joint's equation weighted by 1/σ_i (its residual RMS of the previous pass,
// the torque RMS in the first), with a Gaussian prior θ ~ N(θ_0, diag(p²)) around the nominal
// θ_0 (no tool; the configured motor parameters) so that directions the run does not excite
// stay at the nominal value instead of wandering off: θ̂ = argmin ‖W(y − Aθ)‖² + ‖(θ − θ_0)/p‖².
// Three passes (δ, σ updated). Confidence: the posterior covariance (AᵀWᵀWA + diag(1/p²))⁻¹
// with the data term divided by the samples per correlation time of the filtered residual
// (samples closer than 1/(2 f_c) are not independent); ± is 1.96 σ (95 %).
#pragma once

#include <array>
#include <string>
#include <vector>

#include "ilcan/config/robot_config.hpp"
#include "ilcan/estimation/trace_samples.hpp"
#include "ilcan/model/robot_model.hpp"
#include "ilcan/model/tool_regressor.hpp"

namespace ilcan::identification {

struct IdentifyOptions {
  double cutoff_hz = 0;  //!< low-pass of the signals [Hz]; 0 = half the lowest anti-resonance
  int passes = 3;        //!< weighted passes (δ and σ from the previous one)
  //! Prior standard deviations of the tool: mass [kg], first moment [kg m], inertia [kg m^2].
  double prior_mass_kg = 50, prior_moment_kg_m = 10, prior_inertia_kg_m2 = 5;
  //! Prior standard deviation of each motor parameter relative to its configured value [1].
  double prior_motor_relative = 1.0;
};

//! One identified value.
struct Estimate {
  double value = 0;    //!< identified
  double nominal = 0;  //!< the prior (configured) value
  double sigma = 0;    //!< posterior standard deviation (file comment)
  //! How much the run determined it: 1 − σ/prior σ, in [0, 1] (0: only the prior speaks).
  double determined = 0;
};

//! Per joint.
struct JointEstimate {
  Estimate motor_inertia;  //!< M_m [kg m^2]
  Estimate motor_damping;  //!< D_m [Nm s/rad]
  Estimate motor_coulomb;  //!< F_mc [Nm]
  double residual_rms_Nm = 0;  //!< of the last pass, motor side
  double torque_rms_Nm = 0;    //!< of the filtered torque, for scale
};

struct Identification {
  std::array<Estimate, model::kToolParameters> tool;  //!< π (tool_regressor.hpp order)
  double tool_mass_kg = 0;                 //!< m
  model::Vector3d tool_com_m{0, 0, 0};     //!< p_EC = h/m (0 when m ≤ 0)
  model::Vector3d tool_com_sigma_m{0, 0, 0};  //!< first-order σ of p_EC
  model::Matrix3d tool_inertia_C{model::Matrix3d::Zero()};  //!< I about C, axes of E
  std::array<JointEstimate, model::kJoints> joints{};
  std::size_t first_sample = 0;  //!< of the trace, first sample used
  std::size_t samples = 0;       //!< used
  double cutoff_hz = 0;          //!< low-pass used
  double samples_per_correlation = 1;  //!< the covariance's data-term divisor
};

//! Identifies from a decoded trace (file comment).
//! @throws std::runtime_error naming the stretch found when no stretch with every drive in
//!         operation enabled and no frame missing is 1 s + 2/f_c long, or when an option is out
//!         of range.
[[nodiscard]] Identification identify(const config::RobotConfig& cfg,
                                      const model::RobotModel& robot,
                                      const estimation::TraceSamples& trace,
                                      const IdentifyOptions& options = {});

//! A readable table of every value with its nominal, ±95 % and how determined it is.
[[nodiscard]] std::string describe(const Identification& id, const config::RobotConfig& cfg);

//! The configuration variant: `base: <base_path>` and the identified values (tool: mass, centre
//! of mass, inertia about the centre of mass; joints: motor_inertia, motor_damping,
//! motor_coulomb by joint name), each with its ± as a comment.
[[nodiscard]] std::string variant_yaml(const Identification& id, const config::RobotConfig& cfg,
                                       const std::string& base_path);

}  // namespace ilcan::identification
