// The estimation pipeline of eq. (35)–(43). See load_estimator.hpp.
#include "ilcan/estimation/load_estimator.hpp"

#include <Eigen/Cholesky>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <sstream>
#include <stdexcept>
#include <string>

#include "ilcan/model/kinematics.hpp"

namespace ilcan::estimation {
namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

template <class Series>
void check_finite(const Series& s, const char* name) {
  for (Eigen::Index j = 0; j < s.cols(); ++j) {
    for (Eigen::Index i = 0; i < s.rows(); ++i) {
      if (!std::isfinite(s(i, j))) {
        throw std::invalid_argument("estimate_load_states: " + std::string(name) +
                                    " is not finite at sample " + std::to_string(j) + ", row " +
                                    std::to_string(i) + " (" + std::to_string(s(i, j)) + ")");
      }
    }
  }
}

void check_cols(Eigen::Index found, Eigen::Index expected, const char* name) {
  if (found != expected) {
    throw std::invalid_argument("estimate_load_states: " + std::string(name) + " has " +
                                std::to_string(found) + " samples; expected " +
                                std::to_string(expected) + " (as q_m)");
  }
}

model::PointSeries tcp_positions(const model::RobotModel& m, model::ModelWorkspace& ws,
                                 const model::JointSeries& q) {
  model::PointSeries p(3, q.cols());
  for (Eigen::Index j = 0; j < q.cols(); ++j) {
    p.col(j) = model::pose_WE(m, ws, q.col(j)).translation();
  }
  return p;
}

// Input bias of load_estimator.hpp: least squares y − S ≈ a + b t + c t²/2, returns −c.
double fit_input_bias(double dt, const Eigen::VectorXd& y, const Eigen::VectorXd& u) {
  const Eigen::Index n = y.size();
  Eigen::Matrix3d N = Eigen::Matrix3d::Zero();
  Eigen::Vector3d r = Eigen::Vector3d::Zero();
  double P = 0, V = 0;  // S(j) and its velocity, eq. (42a) from zero
  for (Eigen::Index j = 0; j < n; ++j) {
    const double t = static_cast<double>(j) * dt;
    const Eigen::Vector3d phi(1.0, t, 0.5 * t * t);
    N += phi * phi.transpose();
    r += phi * (y(j) - P);
    P += V * dt + 0.5 * dt * dt * u(j);
    V += dt * u(j);
  }
  const Eigen::Vector3d c = N.ldlt().solve(r);
  return std::isfinite(c(2)) ? -c(2) : 0.0;
}

}  // namespace

void validate_input(const EstimatorInput& in) {
  if (!(in.period_s > 0) || !std::isfinite(in.period_s)) {
    throw std::invalid_argument("estimate_load_states: period " + std::to_string(in.period_s) +
                                " s; expected a finite period > 0");
  }
  const Eigen::Index n = in.q_m.cols();
  if (n < kMinEstimatorSamples) {
    throw std::invalid_argument("estimate_load_states: q_m has " + std::to_string(n) +
                                " samples; expected at least " +
                                std::to_string(kMinEstimatorSamples));
  }
  check_cols(in.tau_m.cols(), n, "tau_m");
  check_cols(in.qdd_md.cols(), n, "qdd_md");
  check_cols(in.f_S.cols(), n, "f_S");
  if (in.w_S.cols() != 0) check_cols(in.w_S.cols(), n, "w_S (when given)");
  check_finite(in.q_m, "q_m");
  check_finite(in.tau_m, "tau_m");
  check_finite(in.qdd_md, "qdd_md");
  check_finite(in.f_S, "f_S");
  check_finite(in.w_S, "w_S");
}

EstimatorResult estimate_load_states(const model::RobotModel& model,
                                     const std::array<model::ElasticJoint, model::kJoints>& joints,
                                     const EstimatorInput& input,
                                     const EstimatorOptions& options) {
  const auto t_start = Clock::now();
  validate_input(input);
  const double dt = input.period_s;
  const Eigen::Index n = input.q_m.cols();
  const auto T = static_cast<std::size_t>(n);
  EstimatorResult r;
  r.period_s = dt;

  // Eq. (35).
  auto t0 = Clock::now();
  RoughEstimate rough =
      rough_load_estimate(joints, dt, input.q_m, input.tau_m, input.qdd_md, options.rough);
  r.rough_s = seconds_since(t0);

  // Eq. (37)–(41).
  t0 = Clock::now();
  model::ModelWorkspace ws(model);
  IdkResult idk =
      inverse_differential_kinematics(model, ws, dt, rough.q_l, rough.qd_l, input.f_S, input.w_S,
                                      options.idk);
  r.idk_s = seconds_since(t0);

  // Eq. (42)–(43), one joint at a time.
  t0 = Clock::now();
  const KalmanModel kkf = kinematic_model(dt);
  r.q_l.resize(model::kJoints, n);
  r.qd_l.resize(model::kJoints, n);
  r.q_l_std.resize(model::kJoints, n);
  Eigen::VectorXd y(n);
  Eigen::VectorXd u(n);
  const KkfStart& s = options.start;
  KalmanParams start;
  start.R = s.measurement_std_rad * s.measurement_std_rad;
  const Matrix2d BBt = kkf.B * kkf.B.transpose();
  start.Q = s.acceleration_std_rad_s2 * s.acceleration_std_rad_s2 *
            (BBt + 1e-3 * Eigen::Vector2d(BBt.diagonal()).asDiagonal().toDenseMatrix());
  start.P1 = Eigen::Vector2d(s.position_std_rad * s.position_std_rad,
                             s.velocity_std_rad_s * s.velocity_std_rad_s)
                 .asDiagonal();
  for (int i = 0; i < model::kJoints; ++i) {
    y = rough.q_l.row(i).transpose();
    u = idk.qdd_l.row(i).transpose();
    const double bias = options.remove_input_bias ? fit_input_bias(dt, y, u) : 0.0;
    u.array() -= bias;
    idk.qdd_l.row(i) = u.transpose();
    KalmanParams p0 = start;
    p0.x1 << y(0), idk.qd_l(i, 0);
    const EmFit fit = fit_em(kkf, p0, y.data(), u.data(), T, options.em);
    JointFit& jf = r.fit[static_cast<std::size_t>(i)];
    jf.em_iterations = fit.iterations;
    jf.converged = fit.converged;
    jf.log_likelihood = fit.log_likelihood.back();
    jf.log_likelihood_history = fit.log_likelihood;
    jf.Q = fit.params.Q;
    jf.R = fit.params.R;
    jf.x1 = fit.params.x1;
    jf.P1 = fit.params.P1;
    jf.input_bias = bias;
    for (std::size_t t = 0; t < T; ++t) {
      const auto j = static_cast<Eigen::Index>(t);
      r.q_l(i, j) = fit.smoother.x_smooth[t](0);
      r.qd_l(i, j) = fit.smoother.x_smooth[t](1);
      r.q_l_std(i, j) = std::sqrt(std::max(fit.smoother.P_smooth[t](0, 0), 0.0));
    }
  }
  r.kkf_s = seconds_since(t0);

  r.qdd_l = std::move(idk.qdd_l);
  r.qd_l_idk = std::move(idk.qd_l);
  r.pdd_WS = std::move(idk.pdd_WS);
  r.condition_number = std::move(idk.condition_number);
  r.max_condition_number = idk.max_condition_number;
  r.damped_samples = idk.damped_samples;
  r.p_WE = tcp_positions(model, ws, r.q_l);
  r.p_WE_rough = tcp_positions(model, ws, rough.q_l);
  r.q_l_rough = std::move(rough.q_l);
  r.qd_l_rough = std::move(rough.qd_l);
  r.total_s = seconds_since(t_start);
  return r;
}

std::string summary(const EstimatorResult& r) {
  std::ostringstream o;
  char line[256];
  std::snprintf(line, sizeof line, "load-side estimate: %ld samples at %.6g s\n",
                static_cast<long>(r.samples()), r.period_s);
  o << line;
  for (int i = 0; i < model::kJoints; ++i) {
    const JointFit& f = r.fit[static_cast<std::size_t>(i)];
    std::snprintf(line, sizeof line,
                  "  joint %d: EM %d iterations (%s), log-likelihood %.6g, sqrt(R) %.3g rad, "
                  "sqrt(Q) diag %.3g rad, %.3g rad/s\n",
                  i + 1, f.em_iterations, f.converged ? "converged" : "iteration cap",
                  f.log_likelihood, std::sqrt(f.R), std::sqrt(std::max(f.Q(0, 0), 0.0)),
                  std::sqrt(std::max(f.Q(1, 1), 0.0)));
    o << line;
  }
  double rms = 0;
  double worst = 0;
  if (r.p_WE.cols() > 0) {
    const Eigen::VectorXd d = (r.p_WE - r.p_WE_rough).colwise().norm();
    rms = std::sqrt(d.squaredNorm() / static_cast<double>(d.size()));
    worst = d.maxCoeff();
  }
  std::snprintf(line, sizeof line,
                "  inverse differential kinematics: max cond(A A^T) %.3g, %zu damped samples\n"
                "  TCP fused - rough: rms %.3f mm, max %.3f mm\n"
                "  time: rough %.1f ms, IDK %.1f ms, KKF+EM %.1f ms, total %.1f ms\n",
                r.max_condition_number, r.damped_samples, 1e3 * rms, 1e3 * worst, 1e3 * r.rough_s,
                1e3 * r.idk_s, 1e3 * r.kkf_s, 1e3 * r.total_s);
  o << line;
  return o.str();
}

}  // namespace ilcan::estimation
