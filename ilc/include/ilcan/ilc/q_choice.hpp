// The Q filter of each joint chosen automatically (issue 18, beyond the paper): the largest
// cut-off, and at that cut-off the higher order, for which the convergence rates
//   β_r = max_f Q(f) |1 − P̂_u⁻¹ P_u S_p Ŝ_p⁻¹|   (23)
//   β_u = max_f Q(f) |(1 − P_u P̂_u⁻¹) S_p|        (27)
// stay below a margin (< 1) for every joint in a set of "actual" joints around the nominal one:
// the model uncertainty. Q(f) = |Q1|² is real and ≥ 0, so the rates of a candidate Q are
// max_f Q(f)·A(f) with A(f) the envelope over the set of the unfiltered terms, computed once per
// joint (convergence.hpp's grid and models).
//
// The uncertainty set of a joint: K_J × (1 ± u_K) and M_m × (1 ± u_M), each with the load
// inertia M_n at the smallest and the largest M_ii(q) along the trajectory widened by u_L (and
// at the nominal M_n), all 3 × 3 × 3 combinations. The default relative bounds (30 %) are the
// uncertainty assumed of a model that was not identified; an identification (ilcan identify)
// narrows them to its confidences.
//
// Candidates: cut-off scale × the joint's first anti-resonance over kQScaleGrid, orders 2 and 4.
// When no candidate meets the margin, the smallest cut-off of order 2 is taken and reported as
// infeasible.
#pragma once

#include <array>
#include <string>
#include <vector>

#include "ilcan/config/robot_config.hpp"
#include "ilcan/ilc/convergence.hpp"
#include "ilcan/model/elastic_joint.hpp"

namespace ilcan::ilc {

//! Relative bounds of the model uncertainty the choice must be robust to [1].
struct ModelUncertainty {
  double stiffness = 0.3;      //!< u_K: K_J within ×(1 ± u_K)
  double motor_inertia = 0.3;  //!< u_M: M_m within ×(1 ± u_M)
  double load_inertia = 0.3;   //!< u_L: M_n within [min M_ii (1 − u_L), max M_ii (1 + u_L)]
};

//! Cut-off scales tried, as multiples of the first anti-resonance [1], ascending.
inline constexpr std::array<double, 27> kQScaleGrid = {
    0.2,  0.25, 0.3,  0.35, 0.4,  0.45, 0.5,  0.55, 0.6,  0.65, 0.7,  0.75, 0.8, 0.85,
    0.9,  0.95, 1.0,  1.05, 1.1,  1.15, 1.2,  1.25, 1.3,  1.35, 1.4,  1.45, 1.5};

//! What the choice requires of both rates: β < margin [1].
inline constexpr double kQBetaMargin = 0.9;

//! The choice of one joint.
struct QChoice {
  double cutoff_hz = 0;  //!< f_c of Q1 [Hz]
  double scale = 0;      //!< f_c / first anti-resonance [1]
  int order = 2;         //!< Butterworth order of Q1
  double beta_r = 0;     //!< worst β_r over the uncertainty set at this Q [1]
  double beta_u = 0;     //!< worst β_u [1]
  bool feasible = false; //!< both below kQBetaMargin
};

//! The choice per joint (file comment).
//! `orders`: the Butterworth orders tried (2 and/or 4).
//! @throws std::invalid_argument when a relative bound is not in [0, 0.9], an order is not 2
//!         or 4, or as
//!         check_convergence for a configuration without kJoints joints.
[[nodiscard]] std::array<QChoice, model::kJoints> choose_q(
    const config::RobotConfig& cfg, const std::array<model::ElasticJoint, model::kJoints>& joints,
    bool load_side, const InertiaRange& range, double period_s,
    const ModelUncertainty& uncertainty = {}, const std::vector<int>& orders = {2, 4});

//! One line per joint: "j1: Q 6.00 Hz (0.60 x 10.0 Hz) order 2, beta_r 0.81, beta_u 0.33".
[[nodiscard]] std::string describe(const std::array<QChoice, model::kJoints>& choice,
                                   const config::RobotConfig& cfg);

}  // namespace ilcan::ilc
