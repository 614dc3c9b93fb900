// Zero-phase Q filters of the ILC updates (eq. 15, 29, 30) and the signal helpers the offline
// operators share.
//
//   Q(z) = Q1(z⁻¹) Q1(z),   Q1 = Butterworth low-pass of order 2 or 4 (one or two biquads) by
//   the bilinear transform, prewarped so |Q1(e^{j2πf_cT})| = 1/√2 exactly. Then
//   Q(e^{jωT}) = |Q1(e^{jωT})|² is real and ≥ 0 (zero phase), Q = 1 at DC and Q = 1/2 at the
//   cut-off f_c. The 4th order passes more below f_c (|Q| = 0.96 at 0.67 f_c, 0.83 for the 2nd)
//   and stops more above it: what stays unlearned, (1 − Q) of the error, is smaller for the
//   same noise band.
//
// Realization: Q1 run forward, then backward over the whole signal (acausal, offline).
// Edge policy — pad with the boundary value: the signal is extended to the left by x(0) and to
// the right by x(M−1), forever. Trajectories start and end at rest, so this is the natural
// continuation. It is realized exactly up to 1e-13 of the signal: the forward pass starts in the
// steady state of input x(0) (an infinite left padding), runs over x and then over P samples of
// x(M−1) (P = padding(): the filter's transient has decayed below 1e-13 by then), the backward
// pass starts in the steady state of the last forward output and runs back to sample 0 and
// over P samples of the forward output's left steady value x(0). A constant signal is returned
// unchanged; so is each constant end.
#pragma once

#include <array>
#include <complex>
#include <cstddef>
#include <span>

#include <Eigen/Core>

namespace ilcan::ilc {

//! One biquad y = b0 x + b1 x₋₁ + b2 x₋₂ − a1 y₋₁ − a2 y₋₂ (a0 = 1).
struct Biquad {
  double b0 = 1;  //!< feed-forward coefficient of x(j) [1]
  double b1 = 0;  //!< of x(j−1) [1]
  double b2 = 0;  //!< of x(j−2) [1]
  double a1 = 0;  //!< feedback coefficient of y(j−1) [1]
  double a2 = 0;  //!< of y(j−2) [1]

  //! H(z) at a complex z.
  [[nodiscard]] std::complex<double> operator()(std::complex<double> z) const noexcept;
};

//! The zero-phase low-pass Q = Q1(z⁻¹) Q1(z) of one joint. Immutable.
class ZeroPhaseLowPass {
 public:
  //! @param cutoff_hz  cut-off f_c of Q1 [Hz] (where |Q1| = 1/√2, |Q| = 1/2)
  //! @param period_s   sample period T [s]
  //! @param order      Butterworth order of Q1: 2 or 4
  //! @throws std::invalid_argument when T is not finite and > 0, f_c not in (0, 0.45/T) or the
  //!         order is not 2 or 4.
  ZeroPhaseLowPass(double cutoff_hz, double period_s, int order = 2);

  [[nodiscard]] double cutoff_hz() const noexcept { return cutoff_hz_; }  //!< f_c [Hz]
  [[nodiscard]] double period_s() const noexcept { return period_s_; }    //!< T [s]
  [[nodiscard]] int order() const noexcept { return 2 * sections_; }     //!< of Q1
  //! The causal Q1 of order 2 (of order 4: its first biquad; section(1) is the second).
  [[nodiscard]] const Biquad& q1() const noexcept { return q1_[0]; }
  [[nodiscard]] const Biquad& section(std::size_t i) const noexcept { return q1_[i]; }
  //! Samples of boundary-value padding each side (the transient decays below 1e-13 in them).
  [[nodiscard]] std::size_t padding() const noexcept { return padding_; }

  //! Q1(e^{j2πfT}) at f [Hz] (causal half).
  [[nodiscard]] std::complex<double> q1_response(double f_hz) const noexcept;
  //! Q(e^{j2πfT}) = |Q1(e^{j2πfT})|² at f [Hz]: real, in [0, 1], 1 at DC.
  [[nodiscard]] double response(double f_hz) const noexcept;

  //! Q x over a whole signal with the boundary-value edge policy (file comment).
  //! An empty signal returns empty.
  [[nodiscard]] Eigen::VectorXd apply(const Eigen::VectorXd& x) const;

 private:
  double cutoff_hz_;
  double period_s_;
  std::array<Biquad, 2> q1_{};
  int sections_ = 1;
  std::size_t padding_ = 0;
};

//! Central-difference derivative [unit/s] of a signal sampled at T, with the same edge policy
//! (x(−1) = x(0), x(M) = x(M−1)): ẋ(j) = (x(j+1) − x(j−1))/(2T). Second order accurate inside;
//! at the edges exact for a signal at rest there. Used where an improper inverse needs the
//! derivative of a learned or measured signal (which is smooth after Q filtering).
[[nodiscard]] Eigen::VectorXd central_derivative(const Eigen::VectorXd& x, double period_s);
//! Second central difference ẍ(j) = (x(j+1) − 2x(j) + x(j−1))/T², same edge policy.
[[nodiscard]] Eigen::VectorXd central_second_derivative(const Eigen::VectorXd& x,
                                                        double period_s);

}  // namespace ilcan::ilc
