// Real polynomials as coefficient vectors, highest power first (MATLAB / SciPy order):
// {a0, a1, ..., an} is a0 x^n + a1 x^(n-1) + ... + an. Configure-time and offline code.
#pragma once

#include <complex>
#include <vector>

namespace ilcan::model {

using Polynomial = std::vector<double>;  //!< coefficients, highest power first

namespace poly {

//! p(x) by Horner's rule; an empty polynomial is 0.
[[nodiscard]] std::complex<double> evaluate(const Polynomial& p, std::complex<double> x) noexcept;
[[nodiscard]] double evaluate(const Polynomial& p, double x) noexcept;

//! Without leading zero coefficients ({0} stays {0}; {} becomes {0}).
[[nodiscard]] Polynomial trim(const Polynomial& p);

//! Degree after trimming; the zero polynomial has degree 0.
[[nodiscard]] int degree(const Polynomial& p) noexcept;

//! Whether every coefficient is 0.
[[nodiscard]] bool is_zero(const Polynomial& p) noexcept;

//! a · b.
[[nodiscard]] Polynomial multiply(const Polynomial& a, const Polynomial& b);

//! a + b.
[[nodiscard]] Polynomial add(const Polynomial& a, const Polynomial& b);

//! c · p.
[[nodiscard]] Polynomial scale(const Polynomial& p, double c);

//! All roots with multiplicity. Exact zero trailing coefficients give exact roots at 0; the
//! rest are eigenvalues of the companion matrix of the polynomial rescaled so its roots have
//! unit geometric mean magnitude, polished by Newton steps on the original. Complex roots come
//! in exact conjugate pairs. Sorted by magnitude, then by imaginary part.
//! @throws std::invalid_argument for the zero polynomial or non-finite coefficients.
[[nodiscard]] std::vector<std::complex<double>> roots(const Polynomial& p);

//! leading · Π (x − r_i). Complex roots must come in conjugate pairs (to 1e-9 relative).
//! @throws std::invalid_argument when they do not.
[[nodiscard]] Polynomial from_roots(const std::vector<std::complex<double>>& roots,
                                    double leading = 1.0);

}  // namespace poly
}  // namespace ilcan::model
