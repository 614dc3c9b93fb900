// Convergence check of the two ILC stages from frequency responses, per joint:
//   β_r = max_f |Q (1 − P̂_u⁻¹ P_u S_p Ŝ_p⁻¹)|      (23)
//   β_u = max_f |Q (1 − P_u P̂_u⁻¹) S_p|             (27)
//   S_p = 1/(1 + C P_mu)                             (sensitivity of the PID loop, eq. 20)
// over a log grid from 0.01 Hz to 0.99·Nyquist, with C(z) the configured discrete PID
// (pid.hpp: C(z) = kp + ki T/(1 − z⁻¹) + kd (1 − z⁻¹)/((τ + T) − τ z⁻¹)), Q = |Q1|².
// The "actual" P_u and P_mu are the ZOH-discretized models of the varied joint (the torque is
// held over a period and the outputs sampled: this includes the half-sample delay the offline
// continuous-time inversion does not know); the nominal P̂_u is the continuous nominal model
// the learning filters invert; Ŝ_p uses the discretized nominal P̂_mu. The s, s² factors of the
// torque ILC's P_u cancel in P_u P̂_u⁻¹, so β_u is the same for P_lu and P_lu s².
// Variations: the nominal joint, and the load inertia M_n replaced by each of a set of values
// (e.g. the diagonal of M(q) along the trajectory, load_inertia_range()).
#pragma once

#include <array>
#include <complex>
#include <string>
#include <vector>

#include "ilcan/config/robot_config.hpp"
#include "ilcan/ilc/q_filter.hpp"
#include "ilcan/model/elastic_joint.hpp"
#include "ilcan/model/joint_trajectory.hpp"
#include "ilcan/model/robot_model.hpp"

namespace ilcan::ilc {

//! The maximum over frequency of a magnitude response.
struct Peak {
  double value = 0;         //!< max |·| [1]
  double frequency_hz = 0;  //!< where it is reached [Hz]
};

//! C(e^{j2πfT}) of the configured PID [Nm/rad].
[[nodiscard]] std::complex<double> pid_response(const config::PidGains& g, double period_s,
                                                double f_hz) noexcept;

//! β_r, β_u and max |S_p| of one joint against one "actual" joint.
struct Rates {
  Peak beta_r;       //!< eq. (23)
  Peak beta_u;       //!< eq. (27)
  Peak sensitivity;  //!< max |S_p| of the actual loop
};

//! The unfiltered terms of the rates over the frequency grid: |1 − P̂_u⁻¹ P_u S_p Ŝ_p⁻¹| (23),
//! |(1 − P_u P̂_u⁻¹) S_p| (27) and |S_p|. β of a Q filter is max_f Q(f)·term, Q(f) ≥ 0.
struct RateSpectrum {
  std::vector<double> f_hz;         //!< the grid [Hz]
  std::vector<double> reference;    //!< of β_r [1]
  std::vector<double> torque;       //!< of β_u [1]
  std::vector<double> sensitivity;  //!< |S_p| of the actual loop [1]
};
[[nodiscard]] RateSpectrum rate_spectrum(const model::ElasticJoint& nominal,
                                         const model::ElasticJoint& actual,
                                         const config::PidGains& pid, double period_s,
                                         bool load_side);

//! Rates for nominal model `nominal`, actual joint `actual`, PID `pid`, Q filter `q`, learning
//! side (load: P_u = P_lu; motor: P_u = P_mu).
[[nodiscard]] Rates convergence_rates(const model::ElasticJoint& nominal,
                                      const model::ElasticJoint& actual,
                                      const config::PidGains& pid, const ZeroPhaseLowPass& q,
                                      bool load_side);

//! Smallest and largest M_ii(q_ld(t)) along a trajectory (every `stride`-th sample and the
//! last), per joint [kg m^2]. @throws std::invalid_argument for stride 0 or an empty trajectory.
struct InertiaRange {
  std::array<double, model::kJoints> min{};  //!< smallest M_ii [kg m^2]
  std::array<double, model::kJoints> max{};  //!< largest M_ii [kg m^2]
};
[[nodiscard]] InertiaRange load_inertia_range(const model::RobotModel& robot,
                                              const model::JointTrajectory& traj,
                                              std::size_t stride);

//! The check of one joint.
struct JointConvergence {
  Rates nominal;             //!< the nominal joint as actual
  Rates worst;               //!< largest β_r, β_u, |S_p| over the inertia variations
  double worst_beta_r_inertia = 0;  //!< M_n at which worst.beta_r occurs [kg m^2]
  double worst_beta_u_inertia = 0;  //!< M_n at which worst.beta_u occurs [kg m^2]
};

//! The check of all joints, with the warnings.
struct ConvergenceReport {
  std::array<JointConvergence, model::kJoints> joints;  //!< per joint
  //! One text per β ≥ 1, naming the joint, the quantity, its value, frequency and inertia.
  std::vector<std::string> warnings;
};

//! Runs convergence_rates for every joint: the nominal joint and each load inertia in
//! {range.min, (min+nominal)/2, nominal, (nominal+max)/2, range.max}.
[[nodiscard]] ConvergenceReport check_convergence(
    const config::RobotConfig& cfg, const std::array<model::ElasticJoint, model::kJoints>& joints,
    const std::array<ZeroPhaseLowPass, model::kJoints>& q, bool load_side,
    const InertiaRange& range);

}  // namespace ilcan::ilc
