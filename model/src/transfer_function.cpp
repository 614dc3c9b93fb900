// Continuous and discrete transfer functions; ZOH (matrix exponential of the controllable
// canonical form in sample-normalized time) and Tustin discretization.
#include "ilcan/model/transfer_function.hpp"

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <string>
#include <unsupported/Eigen/MatrixFunctions>
#include <utility>

namespace ilcan::model {
namespace {

using Complex = std::complex<double>;

void check_finite(const Polynomial& p, const char* what) {
  for (const double c : p) {
    if (!std::isfinite(c)) {
      throw std::invalid_argument(std::string("transfer function: non-finite coefficient in the ") +
                                  what);
    }
  }
}

void check_den(const Polynomial& den) {
  if (den.empty() || poly::is_zero(den)) {
    throw std::invalid_argument("transfer function: expected a non-zero denominator");
  }
  check_finite(den, "denominator");
}

// An empty numerator is the zero polynomial; leading zeros go.
void normalize_num(Polynomial& p) {
  if (p.empty()) p = {0.0};
  p = poly::trim(p);
}

// Cancels common exact factors s (trailing zero coefficients of both), so that products such
// as P_lu · P_mu⁻¹ or G · s stay evaluable at s = 0.
void cancel_origin(Polynomial& n, Polynomial& d) {
  if (poly::is_zero(n)) return;
  while (n.size() > 1 && d.size() > 1 && n.back() == 0.0 && d.back() == 0.0) {
    n.pop_back();
    d.pop_back();
  }
}

// Pads p with leading zeros to size n.
Polynomial pad(const Polynomial& p, std::size_t n) {
  Polynomial r(n - p.size(), 0.0);
  r.insert(r.end(), p.begin(), p.end());
  return r;
}

// Π over multiplicity of (z-1)^a (z+1)^b.
Polynomial tustin_factor(int a, int b) {
  Polynomial p{1.0};
  for (int i = 0; i < a; ++i) p = poly::multiply(p, {1.0, -1.0});
  for (int i = 0; i < b; ++i) p = poly::multiply(p, {1.0, 1.0});
  return p;
}

DiscreteTransferFunction tustin(const TransferFunction& g, double T, double prewarp_hz) {
  double K = 2.0 / T;
  if (prewarp_hz > 0) {
    const double w = 2.0 * std::numbers::pi * prewarp_hz;
    K = w / std::tan(w * T / 2.0);
  }
  const Polynomial den = poly::trim(g.den());
  const int n = poly::degree(den);
  const Polynomial num = pad(poly::trim(g.num()), den.size());
  // Σ c_k s^k → Σ c_k K^k (z−1)^k (z+1)^(n−k), k = power of s = n − index.
  auto map = [&](const Polynomial& p) {
    Polynomial out(static_cast<std::size_t>(n) + 1, 0.0);
    for (std::size_t i = 0; i < p.size(); ++i) {
      const int k = n - static_cast<int>(i);
      if (p[i] == 0.0) continue;
      out = poly::add(out, poly::scale(tustin_factor(k, n - k), p[i] * std::pow(K, k)));
    }
    return out;
  };
  Polynomial nz = map(num);
  Polynomial dz = map(den);
  const double lead = dz.front();
  return DiscreteTransferFunction(poly::trim(poly::scale(nz, 1.0 / lead)),
                                  poly::scale(dz, 1.0 / lead), T);
}

DiscreteTransferFunction zoh(const TransferFunction& g, double T) {
  const Polynomial den_s = poly::trim(g.den());
  const std::size_t n = den_s.size() - 1;
  const Polynomial num_s = pad(poly::trim(g.num()), den_s.size());
  if (n == 0) return DiscreteTransferFunction({num_s[0] / den_s[0]}, {1.0}, T);
  // Sample-normalized time x = sT keeps the companion matrix well scaled: the coefficient of
  // s^(n−i) times T^i (the ratio is unchanged), then a monic denominator.
  Polynomial d(n + 1);
  Polynomial c(n + 1);
  double Ti = 1.0;
  for (std::size_t i = 0; i <= n; ++i) {
    d[i] = den_s[i] * Ti;
    c[i] = num_s[i] * Ti;
    Ti *= T;
  }
  const double lead = d[0];
  for (std::size_t i = 0; i <= n; ++i) {
    d[i] /= lead;
    c[i] /= lead;
  }
  const double D = c[0];
  for (std::size_t i = 0; i <= n; ++i) c[i] -= D * d[i];  // strictly proper remainder
  // Controllable canonical form: ξ^(n) + Σ d ξ^(j) = u, y = Σ c ξ^(j) (+ D u).
  const auto N = static_cast<Eigen::Index>(n);
  Eigen::MatrixXd M = Eigen::MatrixXd::Zero(N + 1, N + 1);
  for (Eigen::Index j = 0; j + 1 < N; ++j) M(j, j + 1) = 1.0;
  Eigen::RowVectorXd C(N);
  for (Eigen::Index j = 0; j < N; ++j) {
    M(N - 1, j) = -d[n - static_cast<std::size_t>(j)];
    C(j) = c[n - static_cast<std::size_t>(j)];
  }
  M(N - 1, N) = 1.0;  // B
  // exp([[A, B], [0, 0]]) = [[Φ, Γ], [0, 1]] over one (normalized) period.
  const Eigen::MatrixXd E = M.exp();
  const Eigen::MatrixXd Phi = E.topLeftCorner(N, N);
  Eigen::VectorXd v = E.topRightCorner(N, 1);
  // Poles map exactly as z = e^{pT} (an integrator stays exactly at z = 1).
  std::vector<Complex> pz;
  for (const Complex& p : g.poles()) pz.push_back(std::exp(p * T));
  const Polynomial dz = poly::from_roots(pz);
  // Numerator from the Markov parameters h_0 = D, h_i = C Φ^(i−1) Γ: num = H · den, truncated.
  std::vector<double> h(n + 1);
  h[0] = D;
  for (std::size_t i = 1; i <= n; ++i) {
    h[i] = C * v;
    v = Phi * v;
  }
  Polynomial nz(n + 1, 0.0);
  for (std::size_t j = 0; j <= n; ++j) {
    for (std::size_t i = 0; i <= j; ++i) nz[j] += dz[j - i] * h[i];
  }
  return DiscreteTransferFunction(poly::trim(nz), dz, T);
}

}  // namespace

std::vector<Mode> modes(const std::vector<Complex>& roots_s) {
  std::vector<Mode> m;
  for (const Complex& r : roots_s) {
    if (r.imag() <= 0) continue;
    const double wn = std::abs(r);
    m.push_back({wn / (2.0 * std::numbers::pi), -r.real() / wn});
  }
  std::sort(m.begin(), m.end(),
            [](const Mode& a, const Mode& b) { return a.frequency_hz < b.frequency_hz; });
  return m;
}

std::vector<Mode> modes(const std::vector<Complex>& roots_z, double period_s) {
  std::vector<Complex> s;
  for (const Complex& z : roots_z) {
    if (z.imag() > 0) s.push_back(std::log(z) / period_s);
  }
  return modes(s);
}

// --- TransferFunction ------------------------------------------------------------------------

TransferFunction::TransferFunction(Polynomial num, Polynomial den)
    : num_(std::move(num)), den_(std::move(den)) {
  normalize_num(num_);
  check_den(den_);
  check_finite(num_, "numerator");
  den_ = poly::trim(den_);
  cancel_origin(num_, den_);
}

int TransferFunction::relative_degree() const noexcept {
  if (poly::is_zero(num_)) return std::numeric_limits<int>::max();
  return poly::degree(den_) - poly::degree(num_);
}

Complex TransferFunction::operator()(Complex s) const noexcept {
  return poly::evaluate(num_, s) / poly::evaluate(den_, s);
}

Complex TransferFunction::frequency_response(double f_hz) const noexcept {
  return (*this)(Complex(0.0, 2.0 * std::numbers::pi * f_hz));
}

double TransferFunction::dc_gain() const noexcept {
  const double n0 = num_.back();
  const double d0 = den_.back();
  if (d0 != 0.0) return n0 / d0;
  if (n0 == 0.0) return std::numeric_limits<double>::quiet_NaN();
  // Sign of G(s) for small s > 0: n0 over the lowest non-zero denominator coefficient.
  const auto low = std::find_if(den_.rbegin(), den_.rend(), [](double c) { return c != 0.0; });
  return std::copysign(std::numeric_limits<double>::infinity(), n0 * *low);
}

std::vector<Complex> TransferFunction::poles() const { return poly::roots(den_); }

std::vector<Complex> TransferFunction::zeros() const {
  if (poly::is_zero(num_) || poly::degree(num_) == 0) return {};
  return poly::roots(num_);
}

TransferFunction TransferFunction::times_s(int k) const {
  Polynomial n = num_;
  Polynomial d = den_;
  for (int i = 0; i < k; ++i) n.push_back(0.0);
  for (int i = 0; i < -k; ++i) d.push_back(0.0);
  return {n, d};  // the constructor cancels common factors s
}

TransferFunction TransferFunction::inverse() const {
  if (poly::is_zero(num_)) {
    throw std::invalid_argument("transfer function: cannot invert G = 0");
  }
  return {den_, num_};
}

TransferFunction TransferFunction::normalized() const {
  const double lead = den_.front();
  return {poly::scale(num_, 1.0 / lead), poly::scale(den_, 1.0 / lead)};
}

TransferFunction operator*(const TransferFunction& a, const TransferFunction& b) {
  return {poly::multiply(a.num_, b.num_), poly::multiply(a.den_, b.den_)};
}

TransferFunction operator*(double c, const TransferFunction& g) {
  return {poly::scale(g.num_, c), g.den_};
}

// --- DiscreteTransferFunction ----------------------------------------------------------------

DiscreteTransferFunction::DiscreteTransferFunction(Polynomial num, Polynomial den, double period_s)
    : num_(std::move(num)), den_(std::move(den)), period_s_(period_s) {
  normalize_num(num_);
  check_den(den_);
  check_finite(num_, "numerator");
  den_ = poly::trim(den_);
  if (!(period_s > 0) || !std::isfinite(period_s)) {
    throw std::invalid_argument("discrete transfer function: expected a period > 0 s, found " +
                                std::to_string(period_s));
  }
}

int DiscreteTransferFunction::relative_degree() const noexcept {
  if (poly::is_zero(num_)) return std::numeric_limits<int>::max();
  return poly::degree(den_) - poly::degree(num_);
}

Complex DiscreteTransferFunction::operator()(Complex z) const noexcept {
  return poly::evaluate(num_, z) / poly::evaluate(den_, z);
}

Complex DiscreteTransferFunction::frequency_response(double f_hz) const noexcept {
  return (*this)(std::polar(1.0, 2.0 * std::numbers::pi * f_hz * period_s_));
}

double DiscreteTransferFunction::dc_gain() const noexcept {
  const double n1 = poly::evaluate(num_, 1.0);
  const double d1 = poly::evaluate(den_, 1.0);
  if (d1 != 0.0) return n1 / d1;
  if (n1 == 0.0) return std::numeric_limits<double>::quiet_NaN();
  return std::copysign(std::numeric_limits<double>::infinity(), n1);
}

std::vector<Complex> DiscreteTransferFunction::poles() const { return poly::roots(den_); }

std::vector<Complex> DiscreteTransferFunction::zeros() const {
  if (poly::is_zero(num_) || poly::degree(num_) == 0) return {};
  return poly::roots(num_);
}

std::vector<double> DiscreteTransferFunction::filter(std::span<const double> u) const {
  if (relative_degree() < 0) {
    throw std::invalid_argument(
        "discrete transfer function: filter() needs a causal H "
        "(deg num <= deg den)");
  }
  const std::size_t n = den_.size();
  const double a0 = den_.front();
  Polynomial a = poly::scale(den_, 1.0 / a0);
  Polynomial b = poly::scale(pad(num_, n), 1.0 / a0);
  std::vector<double> state(n, 0.0);  // state[n-1] stays 0
  std::vector<double> y(u.size());
  for (std::size_t k = 0; k < u.size(); ++k) {
    const double yk = b[0] * u[k] + state[0];
    for (std::size_t i = 1; i < n; ++i) {
      state[i - 1] = b[i] * u[k] - a[i] * yk + (i < n - 1 ? state[i] : 0.0);
    }
    y[k] = yk;
  }
  return y;
}

DiscreteTransferFunction discretize(const TransferFunction& g, double period_s,
                                    Discretization method, double prewarp_hz) {
  if (!(period_s > 0) || !std::isfinite(period_s)) {
    throw std::invalid_argument("discretize: expected a period > 0 s, found " +
                                std::to_string(period_s));
  }
  if (!g.is_proper()) {
    throw std::invalid_argument(
        "discretize: expected a proper G(s) (deg num <= deg den), found "
        "relative degree " +
        std::to_string(g.relative_degree()));
  }
  if (prewarp_hz < 0 || prewarp_hz >= 0.5 / period_s) {
    throw std::invalid_argument("discretize: expected 0 <= prewarp < Nyquist (" +
                                std::to_string(0.5 / period_s) + " Hz), found " +
                                std::to_string(prewarp_hz) + " Hz");
  }
  if (method == Discretization::kTustin) return tustin(g, period_s, prewarp_hz);
  return zoh(g, period_s);
}

}  // namespace ilcan::model
