// Linear SISO transfer functions as polynomial ratios: continuous G(s) = num(s)/den(s) and
// discrete H(z) = num(z)/den(z) at a sample period T, with frequency responses, poles, zeros,
// modes and discretization. Coefficients are highest power first (see polynomial.hpp).
// Configure-time and offline code: constructors and discretize() throw on bad input.
//
// Discretization (discretize()):
//   ZOH (default) — the step-invariant equivalent: exact for a plant driven through a
//     zero-order hold (a drive holds its torque set-point over the period) and sampled at the
//     period (the encoders), which is what the controller and the learning see. Poles map as
//     z = e^{pT}; the frequency response is G(jω) delayed by about half a sample (phase
//     −ωT/2) and a relative degree r ≥ 2 adds r−1 sampling zeros (one on or outside the
//     unit circle for r ≥ 3: invert such models with care, e.g. zero-phase).
//   Tustin — s = K (z−1)/(z+1), K = 2/T (or prewarped so a chosen frequency maps exactly):
//     H(e^{jωT}) = G(j K tan(ωT/2)), no delay, stable zeros stay stable; frequency warping
//     is ≈ 0.8 % at 50 Hz for T = 1 ms.
#pragma once

#include <complex>
#include <span>
#include <vector>

#include "ilcan/model/polynomial.hpp"

namespace ilcan::model {

//! A lightly damped (or any complex) root pair, s = −ζω_n ± jω_n√(1−ζ²).
struct Mode {
  double frequency_hz = 0;   //!< natural frequency ω_n/(2π) [Hz]
  double damping_ratio = 0;  //!< ζ [-]
};

//! Modes of the complex roots with positive imaginary part of a continuous polynomial,
//! lowest frequency first.
[[nodiscard]] std::vector<Mode> modes(const std::vector<std::complex<double>>& roots_s);

//! Modes of discrete roots, mapped back by s = ln(z)/T; real or negative-real z are skipped.
[[nodiscard]] std::vector<Mode> modes(const std::vector<std::complex<double>>& roots_z,
                                      double period_s);

//! Continuous G(s) = num(s)/den(s). Common factors s of num and den are cancelled on
//! construction (exact zero constant terms), so products like P_lu · P_mu⁻¹ or P_mu · s stay
//! evaluable at s = 0; no other cancellation is done.
class TransferFunction {
 public:
  //! @throws std::invalid_argument for an empty or zero denominator or non-finite coefficients.
  TransferFunction(Polynomial num, Polynomial den);

  [[nodiscard]] const Polynomial& num() const noexcept { return num_; }  //!< numerator in s
  [[nodiscard]] const Polynomial& den() const noexcept { return den_; }  //!< denominator in s

  //! deg den − deg num (negative for an improper G).
  [[nodiscard]] int relative_degree() const noexcept;
  [[nodiscard]] bool is_proper() const noexcept { return relative_degree() >= 0; }

  //! G(s) at a complex s.
  [[nodiscard]] std::complex<double> operator()(std::complex<double> s) const noexcept;
  //! G(j 2π f) at f [Hz].
  [[nodiscard]] std::complex<double> frequency_response(double f_hz) const noexcept;
  //! G(0); ±inf when den(0) = 0 (an integrator), NaN for 0/0.
  [[nodiscard]] double dc_gain() const noexcept;

  [[nodiscard]] std::vector<std::complex<double>> poles() const;  //!< roots of den [rad/s]
  [[nodiscard]] std::vector<std::complex<double>> zeros() const;  //!< roots of num [rad/s]

  //! G(s) · s^k (k may be negative); common factors s cancel, so P_mu(s)·s of the paper's
  //! torque ILC (eq. 26) has no pole at 0.
  [[nodiscard]] TransferFunction times_s(int k) const;
  //! 1/G(s). @throws std::invalid_argument when num is zero.
  [[nodiscard]] TransferFunction inverse() const;
  //! Same G with a monic denominator.
  [[nodiscard]] TransferFunction normalized() const;

  friend TransferFunction operator*(const TransferFunction& a, const TransferFunction& b);
  friend TransferFunction operator*(double c, const TransferFunction& g);

 private:
  Polynomial num_;
  Polynomial den_;
};

//! Discrete H(z) = num(z)/den(z) at sample period T.
class DiscreteTransferFunction {
 public:
  //! @throws std::invalid_argument for a zero denominator, period <= 0 or non-finite values.
  DiscreteTransferFunction(Polynomial num, Polynomial den, double period_s);

  [[nodiscard]] const Polynomial& num() const noexcept { return num_; }  //!< numerator in z
  [[nodiscard]] const Polynomial& den() const noexcept { return den_; }  //!< denominator in z
  [[nodiscard]] double period_s() const noexcept { return period_s_; }   //!< T [s]

  //! deg den − deg num: the delay in samples of a causal H.
  [[nodiscard]] int relative_degree() const noexcept;

  //! H(z) at a complex z.
  [[nodiscard]] std::complex<double> operator()(std::complex<double> z) const noexcept;
  //! H(e^{j 2π f T}) at f [Hz].
  [[nodiscard]] std::complex<double> frequency_response(double f_hz) const noexcept;
  //! H(1); ±inf with a pole at z = 1.
  [[nodiscard]] double dc_gain() const noexcept;

  [[nodiscard]] std::vector<std::complex<double>> poles() const;  //!< roots of den
  [[nodiscard]] std::vector<std::complex<double>> zeros() const;  //!< roots of num

  //! y = H u from rest (direct form II transposed), y.size() = u.size().
  //! @throws std::invalid_argument when H is not causal (deg num > deg den).
  [[nodiscard]] std::vector<double> filter(std::span<const double> u) const;

 private:
  Polynomial num_;
  Polynomial den_;
  double period_s_;
};

enum class Discretization {
  kZeroOrderHold,  //!< step invariant (default; see the file comment)
  kTustin,         //!< bilinear, optionally prewarped
};

//! H(z) of G(s) at period T. prewarp_hz > 0 (Tustin only) makes H(e^{jωT}) = G(jω) exactly at
//! that frequency (below Nyquist).
//! @throws std::invalid_argument when G is improper, T <= 0, or prewarp_hz >= 1/(2T).
[[nodiscard]] DiscreteTransferFunction discretize(
    const TransferFunction& g, double period_s,
    Discretization method = Discretization::kZeroOrderHold, double prewarp_hz = 0.0);

}  // namespace ilcan::model
