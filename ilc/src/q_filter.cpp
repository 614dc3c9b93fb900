// Zero-phase Butterworth Q filter (bilinear transform, prewarped) and central differences.
#include "ilcan/ilc/q_filter.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <sstream>
#include <stdexcept>
#include <vector>

namespace ilcan::ilc {
namespace {

constexpr double kPi = std::numbers::pi;

//! Filters `x` in place through `q` (direct form II transposed), starting in the steady state of
//! a constant input x0 (Q1 has unity DC gain, so the steady output is x0 too).
void run(const Biquad& q, std::vector<double>& x, double x0) {
  double s1 = (q.b1 - q.a1) * x0 + (q.b2 - q.a2) * x0;
  double s2 = (q.b2 - q.a2) * x0;
  for (double& v : x) {
    const double u = v;
    const double y = q.b0 * u + s1;
    s1 = q.b1 * u - q.a1 * y + s2;
    s2 = q.b2 * u - q.a2 * y;
    v = y;
  }
}

}  // namespace

std::complex<double> Biquad::operator()(std::complex<double> z) const noexcept {
  const std::complex<double> zi = 1.0 / z;
  return (b0 + b1 * zi + b2 * zi * zi) / (1.0 + a1 * zi + a2 * zi * zi);
}

ZeroPhaseLowPass::ZeroPhaseLowPass(double cutoff_hz, double period_s, int order)
    : cutoff_hz_(cutoff_hz), period_s_(period_s) {
  if (!std::isfinite(period_s) || period_s <= 0) {
    std::ostringstream m;
    m << "ZeroPhaseLowPass: sample period must be finite and > 0 s, got " << period_s;
    throw std::invalid_argument(m.str());
  }
  if (!std::isfinite(cutoff_hz) || cutoff_hz <= 0 || cutoff_hz >= 0.45 / period_s) {
    std::ostringstream m;
    m << "ZeroPhaseLowPass: cut-off must be in (0, " << 0.45 / period_s << ") Hz (0.45/T), got "
      << cutoff_hz;
    throw std::invalid_argument(m.str());
  }
  if (order != 2 && order != 4) {
    std::ostringstream m;
    m << "ZeroPhaseLowPass: Butterworth order must be 2 or 4, got " << order;
    throw std::invalid_argument(m.str());
  }
  sections_ = order / 2;
  // Each section H(σ) = 1/(σ² + a σ + 1), σ = s/ω_c, a = 2 cos θ for the Butterworth pole
  // angles θ (order 2: π/4, a = √2; order 4: π/8 and 3π/8), with s = K (z−1)/(z+1),
  // K = ω_c / tan(ω_c T/2): σ = c (z−1)/(z+1), c = 1/tan(π f_c T).
  const double c = 1.0 / std::tan(kPi * cutoff_hz * period_s);
  double radius = 0;
  for (int k = 0; k < sections_; ++k) {
    const double theta = kPi * (2.0 * k + 1.0) / (2.0 * order);
    const double a = 2.0 * std::cos(theta);
    const double d = c * c + a * c + 1.0;
    Biquad& q = q1_[static_cast<std::size_t>(k)];
    q.b0 = 1.0 / d;
    q.b1 = 2.0 / d;
    q.b2 = 1.0 / d;
    q.a1 = 2.0 * (1.0 - c * c) / d;
    q.a2 = (c * c - a * c + 1.0) / d;
    // Pole radius √a2 (complex pair; for real poles the larger one bounds it).
    const double disc = q.a1 * q.a1 - 4.0 * q.a2;
    double r = std::sqrt(std::abs(q.a2));
    if (disc >= 0)
      r = std::max(std::abs((-q.a1 + std::sqrt(disc)) / 2), std::abs((-q.a1 - std::sqrt(disc)) / 2));
    radius = std::max(radius, r);
  }
  // Transient ~ n·r^n per section: decay to 1e-13 with margin for the polynomial factor.
  const double n = std::log(1e-15) / std::log(std::max(radius, 1e-3));
  padding_ = static_cast<std::size_t>(sections_) * (static_cast<std::size_t>(std::ceil(n)) + 16);
}

std::complex<double> ZeroPhaseLowPass::q1_response(double f_hz) const noexcept {
  const std::complex<double> z = std::polar(1.0, 2.0 * kPi * f_hz * period_s_);
  std::complex<double> h = 1.0;
  for (int k = 0; k < sections_; ++k) h *= q1_[static_cast<std::size_t>(k)](z);
  return h;
}

double ZeroPhaseLowPass::response(double f_hz) const noexcept {
  return std::norm(q1_response(f_hz));
}

Eigen::VectorXd ZeroPhaseLowPass::apply(const Eigen::VectorXd& x) const {
  const auto m = static_cast<std::size_t>(x.size());
  if (m == 0) return {};
  const double left = x(0);
  const double right = x(x.size() - 1);
  std::vector<double> w(m + 2 * padding_);
  std::fill(w.begin(), w.begin() + static_cast<std::ptrdiff_t>(padding_), left);
  for (std::size_t j = 0; j < m; ++j) w[padding_ + j] = x(static_cast<Eigen::Index>(j));
  std::fill(w.begin() + static_cast<std::ptrdiff_t>(padding_ + m), w.end(), right);
  // Forward through each section, from the steady state of the left padding (unity DC gain:
  // the steady state of every section is the padding value); then backward the same way, from
  // the steady state of the settled right end.
  for (int k = 0; k < sections_; ++k) run(q1_[static_cast<std::size_t>(k)], w, left);
  std::reverse(w.begin(), w.end());
  const double settled = w.front();
  for (int k = 0; k < sections_; ++k) run(q1_[static_cast<std::size_t>(k)], w, settled);
  std::reverse(w.begin(), w.end());
  Eigen::VectorXd y(x.size());
  for (std::size_t j = 0; j < m; ++j) y(static_cast<Eigen::Index>(j)) = w[padding_ + j];
  return y;
}

Eigen::VectorXd central_derivative(const Eigen::VectorXd& x, double period_s) {
  const Eigen::Index m = x.size();
  Eigen::VectorXd d(m);
  for (Eigen::Index j = 0; j < m; ++j) {
    const double prev = x(std::max<Eigen::Index>(j - 1, 0));
    const double next = x(std::min<Eigen::Index>(j + 1, m - 1));
    d(j) = (next - prev) / (2.0 * period_s);
  }
  return d;
}

Eigen::VectorXd central_second_derivative(const Eigen::VectorXd& x, double period_s) {
  const Eigen::Index m = x.size();
  Eigen::VectorXd d(m);
  for (Eigen::Index j = 0; j < m; ++j) {
    const double prev = x(std::max<Eigen::Index>(j - 1, 0));
    const double next = x(std::min<Eigen::Index>(j + 1, m - 1));
    d(j) = (next - 2.0 * x(j) + prev) / (period_s * period_s);
  }
  return d;
}

}  // namespace ilcan::ilc
