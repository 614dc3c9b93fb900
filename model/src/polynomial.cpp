// Polynomial arithmetic and roots (companion matrix eigenvalues, rescaled and polished).
#include "ilcan/model/polynomial.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <stdexcept>
#include <string>

namespace ilcan::model::poly {
namespace {
using Complex = std::complex<double>;
}  // namespace

Complex evaluate(const Polynomial& p, Complex x) noexcept {
  Complex y = 0.0;
  for (const double c : p) y = y * x + c;
  return y;
}

double evaluate(const Polynomial& p, double x) noexcept {
  double y = 0.0;
  for (const double c : p) y = y * x + c;
  return y;
}

Polynomial trim(const Polynomial& p) {
  const auto first = std::find_if(p.begin(), p.end(), [](double c) { return c != 0.0; });
  if (first == p.end()) return {0.0};
  return {first, p.end()};
}

int degree(const Polynomial& p) noexcept {
  const auto first = std::find_if(p.begin(), p.end(), [](double c) { return c != 0.0; });
  if (first == p.end()) return 0;
  return static_cast<int>(p.end() - first) - 1;
}

bool is_zero(const Polynomial& p) noexcept {
  return std::all_of(p.begin(), p.end(), [](double c) { return c == 0.0; });
}

Polynomial multiply(const Polynomial& a, const Polynomial& b) {
  if (a.empty() || b.empty()) return {0.0};
  Polynomial c(a.size() + b.size() - 1, 0.0);
  for (std::size_t i = 0; i < a.size(); ++i) {
    for (std::size_t j = 0; j < b.size(); ++j) c[i + j] += a[i] * b[j];
  }
  return c;
}

Polynomial add(const Polynomial& a, const Polynomial& b) {
  Polynomial c(std::max(a.size(), b.size()), 0.0);
  // Align the constant terms (the ends).
  for (std::size_t i = 0; i < a.size(); ++i) c[c.size() - a.size() + i] += a[i];
  for (std::size_t i = 0; i < b.size(); ++i) c[c.size() - b.size() + i] += b[i];
  return c;
}

Polynomial scale(const Polynomial& p, double c) {
  Polynomial r = p;
  for (double& x : r) x *= c;
  return r;
}

std::vector<Complex> roots(const Polynomial& p_in) {
  for (const double c : p_in) {
    if (!std::isfinite(c)) throw std::invalid_argument("poly::roots: non-finite coefficient");
  }
  if (is_zero(p_in)) throw std::invalid_argument("poly::roots: the zero polynomial");
  Polynomial p = trim(p_in);
  std::vector<Complex> r;
  while (p.size() > 1 && p.back() == 0.0) {  // exact roots at the origin
    p.pop_back();
    r.emplace_back(0.0, 0.0);
  }
  const std::size_t n = p.size() - 1;
  if (n > 0) {
    // x = sigma y puts the roots' geometric mean magnitude at 1.
    const double sigma = std::pow(std::abs(p.back() / p.front()), 1.0 / static_cast<double>(n));
    Eigen::MatrixXd C =
        Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(n), static_cast<Eigen::Index>(n));
    // Monic coefficients in y: b_i = a_i / (a_0 sigma^i), companion in the last row.
    double sigma_i = 1.0;
    for (std::size_t i = 1; i <= n; ++i) {
      sigma_i *= sigma;
      C(static_cast<Eigen::Index>(n) - 1, static_cast<Eigen::Index>(n - i)) =
          -p[i] / (p[0] * sigma_i);
    }
    for (std::size_t i = 0; i + 1 < n; ++i) {
      C(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(i + 1)) = 1.0;
    }
    const Eigen::EigenSolver<Eigen::MatrixXd> eig(C, false);
    Polynomial dp(n);  // derivative, for Newton polishing
    for (std::size_t i = 0; i < n; ++i) dp[i] = p[i] * static_cast<double>(n - i);
    for (Eigen::Index k = 0; k < eig.eigenvalues().size(); ++k) {
      Complex x = eig.eigenvalues()(k) * sigma;
      if (x.imag() < 0) continue;  // its conjugate partner is polished and mirrored
      for (int it = 0; it < 3; ++it) {
        const Complex f = evaluate(p, x);
        const Complex df = evaluate(dp, x);
        if (df == 0.0) break;
        const Complex step = f / df;
        const Complex x1 = x - step;
        if (!(std::abs(evaluate(p, x1)) < std::abs(f))) break;
        x = x1;
      }
      if (eig.eigenvalues()(k).imag() == 0.0) {
        r.emplace_back(x.real(), 0.0);
      } else {
        r.push_back(x);
        r.push_back(std::conj(x));
      }
    }
  }
  std::sort(r.begin(), r.end(), [](const Complex& a, const Complex& b) {
    if (std::abs(a) != std::abs(b)) return std::abs(a) < std::abs(b);
    return a.imag() < b.imag();
  });
  return r;
}

Polynomial from_roots(const std::vector<Complex>& rs, double leading) {
  Polynomial p{leading};
  std::size_t upper = 0;
  std::size_t lower = 0;
  for (const Complex& z : rs) {
    const double tol = 1e-9 * std::max(1.0, std::abs(z));
    if (std::abs(z.imag()) <= tol) {
      p = multiply(p, {1.0, -z.real()});
    } else if (z.imag() > 0) {
      p = multiply(p, {1.0, -2.0 * z.real(), std::norm(z)});
      ++upper;
    } else {
      ++lower;
    }
  }
  if (upper != lower) {
    throw std::invalid_argument(
        "poly::from_roots: expected complex roots in conjugate pairs, "
        "found " +
        std::to_string(upper) + " above and " + std::to_string(lower) + " below the real axis");
  }
  return p;
}

}  // namespace ilcan::model::poly
