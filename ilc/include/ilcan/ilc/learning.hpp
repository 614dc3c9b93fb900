// The two-stage ILC of eq. (21)–(31): the four settings of the paper's experiment, the hybrid
// gains (31), and the learning filters by plant inversion (22, 26), applied offline and
// non-causally to whole error signals of one joint.
//
// Learning filters (file comment of feedforward.hpp for the realizations):
//   reference ILC, L_r = P̂_u⁻¹ P̂_mu (22):  load side (P̂_u = P̂_lu) L_r = N b/k, realized as
//     F1 on the error with its 1st and 2nd derivative by central differences; motor side
//     (P̂_u = P̂_mu) L_r = 1.
//   torque ILC, L_u = P̂_u⁻¹ (26): load side P̂_u = P̂_lu s² on q̈_l, motor side P̂_u = P̂_mu s
//     on q̇_m. Since L_u e_p = L_u (P̂_u μ − q) = μ − P̂_u⁻¹ q exactly, the increment is
//     computed as μ − P̂_u⁻¹ q, never inverting a filtered P̂_u μ: P̂_u⁻¹ q̈_l = P̂_lu⁻¹ q_l is
//     torque_from_load_motion(q̇_l, q̈_l, q⃛_l, q⁗_l) with q̇_l, q̈_l from the estimator and
//     q⃛_l, q⁗_l central differences of q̈_l (the integrator of (P̂_lu s²)⁻¹ takes its constant
//     from the estimated velocity); P̂_u⁻¹ q̇_m = F2 q_m is torque_from_motor_motion(q̇_m, q̈_m),
//     q̈_m a central difference of q̇_m.
//   The Q filter is applied to the raw signals before the derivatives are taken:
//   Q (L x) = L (Q x) for these linear time-invariant operators (up to the edges, where both
//   see signals at rest), and the differences then act on band-limited signals.
//
// Model-following error (24): e_p = P̂_u μ − q with μ = τ_ln + τ_fb, the torque the inner
// plant gets besides the learned τ_nl: μ = (commanded torque) − τ_nl,k. This is the reading
// under which (24)'s P_eu,u = T_u S_p = (P̂_u C P_mu + P_u) S_p and the rate (27) hold: a change
// of τ_nl moves μ by −C P_mu S_p Δτ_nl. (With μ the whole commanded torque, Δe_p would be
// (P̂_u − P_u) S_p Δτ_nl, and plant inversion would not converge for an accurate model.)
// P̂_u μ is P̂_lu s² (or P̂_mu s) by Tustin from the steady state of μ(0).
#pragma once

#include <array>
#include <string>
#include <string_view>

#include "ilcan/ilc/feedforward.hpp"
#include "ilcan/ilc/q_filter.hpp"

namespace ilcan::ilc {

//! The four controller settings of the paper's experiment section.
enum class Setting {
  kRefIlcLoad,        //!< "RefILC(L)": P̂_u = P̂_lu, γ_r ≡ 1, γ_u ≡ 0
  kTrqIlcLoad,        //!< "TrqILC(L)": P̂_u = P̂_lu s², γ_r ≡ 0, γ_u ≡ 1
  kHybridLoad,        //!< "RefILC(L)+TrqILC(L)": P̂_lu and P̂_lu s², gains (31)
  kHybridMotor,       //!< "RefILC(M)+TrqILC(M)": P̂_mu and P̂_mu s, gains (31)
};

//! The paper's name, e.g. "RefILC(L)+TrqILC(L)".
[[nodiscard]] std::string_view to_string(Setting s) noexcept;
//! Exact (case-sensitive) name → setting. @throws std::invalid_argument listing the four.
[[nodiscard]] Setting parse_setting(std::string_view name);
//! Whether the setting learns from load-side signals (estimator) or motor-side (encoders).
[[nodiscard]] bool learns_load_side(Setting s) noexcept;
//! Whether the gains follow eq. (31) (the two hybrid settings) or are fixed.
[[nodiscard]] bool uses_hybrid_gains(Setting s) noexcept;

//! The gains of one joint for one iteration.
struct Gains {
  double gamma_r = 0;  //!< γ_r,k of the reference update (30) [1]
  double gamma_u = 0;  //!< γ_u,k of the torque update (29) [1]
};

//! Eq. (31a): γ_u,k = max(0.2, min(6/γ_u,k−1 · |‖e_p,k‖₂/‖e_p,k−1‖₂ − 1|, 1)).
//! ‖e_p,k−1‖₂ = 0 reads the ratio's |· − 1| as 0 when ‖e_p,k‖₂ = 0 too, else as ∞ (→ 1).
//! @throws std::invalid_argument when γ_u,k−1 ≤ 0 or a norm is negative or not finite.
[[nodiscard]] double gamma_u(double gamma_u_prev, double ep_norm2, double ep_norm2_prev);
//! Eq. (31b): γ_r,k = (1 − 0.8 γ_u,k) min(2 ‖e_k‖∞/‖e_0‖∞, 1). ‖e_0‖∞ = 0 gives min(…) = 0
//! when ‖e_k‖∞ = 0, else 1. @throws std::invalid_argument on a negative or non-finite input.
[[nodiscard]] double gamma_r(double gamma_u_k, double e_inf, double e0_inf);
//! Initial gains of (31): γ_u,0 = 1, γ_r,0 = 0.2.
inline constexpr Gains kInitialGains{0.2, 1.0};

//! Fixed gains of the single-stage settings (γ_r ≡ 1, γ_u ≡ 0 for RefILC(L); γ_r ≡ 0, γ_u ≡ 1
//! for TrqILC(L)). @throws std::invalid_argument for a hybrid setting.
[[nodiscard]] Gains fixed_gains(Setting s);

//! The increment L_r Q e of the reference update (30) [rad, motor side] of one joint.
//! @param e  tracking error (load side q_ld − q̂_l, or motor side q_md − q_m) [rad]
[[nodiscard]] Signal reference_increment(const model::ElasticJoint& j, bool load_side,
                                         const ZeroPhaseLowPass& q, const Signal& e,
                                         double period_s);

//! The increment L_u Q e_p = Q μ − P̂_u⁻¹ Q q of the torque update (29) [Nm] of one joint.
//! @param mu        μ = commanded torque − τ_nl,k [Nm]
//! @param velocity  q̇_l estimate (load side) or q̇_m (motor side) [rad/s]
//! @param accel     q̈_l estimate (load side; unused on the motor side) [rad/s²]
[[nodiscard]] Signal torque_increment(const model::ElasticJoint& j, bool load_side,
                                      const ZeroPhaseLowPass& q, const Signal& mu,
                                      const Signal& velocity, const Signal& accel,
                                      double period_s);

//! e_p = P̂_u μ − q (24): load side P̂_lu s² μ − q̈_l [rad/s²], motor side P̂_mu s μ − q̇_m [rad/s].
//! @param measured  q̈_l (load side) or q̇_m (motor side)
[[nodiscard]] Signal model_following_error(const model::ElasticJoint& j, bool load_side,
                                           const Signal& mu, const Signal& measured,
                                           double period_s);

}  // namespace ilcan::ilc
