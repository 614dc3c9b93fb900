// Least-squares identification (identify.hpp).
#include "ilcan/identification/identify.hpp"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>
#include <stdexcept>

#include "ilcan/ilc/q_filter.hpp"
#include "ilcan/model/dynamics.hpp"
#include "ilcan/model/elastic_joint.hpp"

namespace ilcan::identification {
namespace {

using model::kJoints;
using model::kToolParameters;
constexpr int kParams = kToolParameters + 3 * kJoints;
using Vec = Eigen::Matrix<double, kParams, 1>;
using Mat = Eigen::Matrix<double, kParams, kParams>;

//! The smoothed sign of the feedforward and the plant (ilc/src/feedforward.cpp): tanh(v/v_s),
//! v_s = 0.01 rad/s load side, N·0.01 rad/s motor side.
constexpr double kSignVelocity = 0.01;

bool enabled(std::uint16_t sw) { return (sw & 0x6F) == 0x27; }

//! The longest stretch [first, first + count) of usable samples (file comment of identify.hpp);
//! the torque of sample j needs sample j + 1.
std::pair<std::size_t, std::size_t> usable_stretch(const estimation::TraceSamples& s) {
  const std::size_t n = s.samples();
  auto ok = [&](std::size_t j) {
    for (int i = 0; i < kJoints; ++i) {
      const auto c = static_cast<Eigen::Index>(j);
      if (!enabled(s.statusword(i, c)) || (s.defects(i, c) & estimation::kDefectMask) != 0 ||
          !std::isfinite(s.q_m(i, c)) || !std::isfinite(s.tau_cmd(i, c)))
        return false;
    }
    return true;
  };
  std::size_t best_first = 0, best_count = 0, first = 0, count = 0;
  for (std::size_t j = 0; j + 1 < n; ++j) {
    if (ok(j)) {
      if (count == 0) first = j;
      ++count;
      if (count > best_count) best_first = first, best_count = count;
    } else {
      count = 0;
    }
  }
  return {best_first, best_count};
}

}  // namespace

Identification identify(const config::RobotConfig& cfg, const model::RobotModel& robot,
                        const estimation::TraceSamples& trace, const IdentifyOptions& o) {
  const auto joints = model::elastic_joints(cfg);
  const double T = trace.period_s;
  if (!(T > 0)) throw std::runtime_error("identify: the trace has no sample period");
  double fc = o.cutoff_hz;
  if (fc == 0) {
    double lowest = joints[0].anti_resonance_hz();
    for (const auto& j : joints) lowest = std::min(lowest, j.anti_resonance_hz());
    fc = 0.5 * lowest;
  }
  if (!(fc > 0) || !(fc < 0.45 / T))
    throw std::runtime_error("identify: cut-off " + std::to_string(fc) + " Hz outside (0, " +
                             std::to_string(0.45 / T) + ") Hz");
  if (o.passes < 1 || o.passes > 20)
    throw std::runtime_error("identify: passes must be 1..20, got " + std::to_string(o.passes));
  for (double p : {o.prior_mass_kg, o.prior_moment_kg_m, o.prior_inertia_kg_m2,
                   o.prior_motor_relative})
    if (!(p > 0) || !std::isfinite(p))
      throw std::runtime_error("identify: prior standard deviations must be finite and > 0");

  const auto [first, count] = usable_stretch(trace);
  const auto crop = static_cast<std::size_t>(std::ceil(1.0 / (fc * T)));  // filter edges
  const auto need = 2 * crop + static_cast<std::size_t>(1.0 / T);
  if (count < need) {
    std::ostringstream m;
    m << "identify: the longest stretch with every drive in operation enabled and no frame "
         "missing is " << count << " samples (from trace sample " << first << "); at least "
      << need << " are needed (1 s plus the filter edges at " << fc << " Hz)";
    throw std::runtime_error(m.str());
  }

  // Filtered signals over the stretch, per joint.
  const ilc::ZeroPhaseLowPass lp(fc, T, 2);
  const auto n = static_cast<Eigen::Index>(count);
  model::JointSeries qm(kJoints, n), qdm(kJoints, n), qddm(kJoints, n), tau(kJoints, n);
  for (int i = 0; i < kJoints; ++i) {
    Eigen::VectorXd q(n), t(n);
    for (Eigen::Index c = 0; c < n; ++c) {
      const auto j = static_cast<Eigen::Index>(first) + c;
      q(c) = trace.q_m(i, j);
      const double act = trace.tau_act(i, j + 1);  // the torque applied over [j, j + 1]
      t(c) = std::isfinite(act) ? act : trace.tau_cmd(i, j);
    }
    const Eigen::VectorXd qf = lp.apply(q);
    // The torque of [j, j + 1] acts at j + ½: the mean of two samples is the torque at j, where
    // the central differences of q take the acceleration.
    Eigen::VectorXd tc = t;
    for (Eigen::Index c = 1; c < n; ++c) tc(c) = 0.5 * (t(c - 1) + t(c));
    qm.row(i) = qf.transpose();
    qdm.row(i) = ilc::central_derivative(qf, T).transpose();
    qddm.row(i) = ilc::central_second_derivative(qf, T).transpose();
    tau.row(i) = lp.apply(tc).transpose();
  }

  // Prior.
  Vec theta0 = Vec::Zero(), prior = Vec::Zero();
  for (int k = 0; k < kToolParameters; ++k)
    prior(k) = k == 0 ? o.prior_mass_kg : (k < 4 ? o.prior_moment_kg_m : o.prior_inertia_kg_m2);
  for (int i = 0; i < kJoints; ++i) {
    const auto& j = joints[static_cast<std::size_t>(i)];
    const std::array<double, 3> nom = {j.motor_inertia, j.motor_damping, j.motor_coulomb};
    const std::array<double, 3> floor = {1e-6, 1e-5, 1e-3};
    for (int p = 0; p < 3; ++p) {
      const auto u = static_cast<std::size_t>(p);
      theta0(kToolParameters + 3 * i + p) = nom[u];
      prior(kToolParameters + 3 * i + p) = std::max(o.prior_motor_relative * std::abs(nom[u]), floor[u]);
    }
  }

  const std::size_t lo = crop, hi = count - crop;
  const double spc = std::max(1.0, 1.0 / (2.0 * fc * T));
  model::ModelWorkspace ws(robot);
  model::JointSeries delta = model::JointSeries::Zero(kJoints, n);
  std::array<double, kJoints> sigma{};
  for (int i = 0; i < kJoints; ++i) {
    double s = 0;
    for (std::size_t c = lo; c < hi; ++c) s += std::pow(tau(i, static_cast<Eigen::Index>(c)), 2);
    sigma[static_cast<std::size_t>(i)] = std::max(1e-9, std::sqrt(s / static_cast<double>(hi - lo)));
  }
  Identification id;
  id.first_sample = trace.first_sample + first + lo;
  id.samples = hi - lo;
  id.cutoff_hz = fc;
  id.samples_per_correlation = spc;
  for (int i = 0; i < kJoints; ++i) id.joints[static_cast<std::size_t>(i)].torque_rms_Nm = sigma[static_cast<std::size_t>(i)];

  Vec theta = theta0;
  Mat cov = Mat::Zero();
  for (int pass = 0; pass < o.passes; ++pass) {
    model::JointSeries ddelta(kJoints, n), dddelta(kJoints, n);
    for (int i = 0; i < kJoints; ++i) {
      const Eigen::VectorXd d = delta.row(i).transpose();
      ddelta.row(i) = ilc::central_derivative(d, T).transpose();
      dddelta.row(i) = ilc::central_second_derivative(d, T).transpose();
    }
    Mat H = Mat::Zero();
    Vec g = Vec::Zero();
    model::JointSeries load_torque = model::JointSeries::Zero(kJoints, n);
    model::JointSeries y_all(kJoints, n), yhat_all = model::JointSeries::Zero(kJoints, n);
    std::vector<Eigen::Matrix<double, kJoints, kParams>> rows;
    rows.reserve(hi - lo);
    for (std::size_t cu = 0; cu < count; ++cu) {
      const auto c = static_cast<Eigen::Index>(cu);
      model::JointVector q, qd, qdd;
      for (int i = 0; i < kJoints; ++i) {
        const double N = joints[static_cast<std::size_t>(i)].gear_ratio;
        q(i) = qm(i, c) / N - delta(i, c);
        qd(i) = qdm(i, c) / N - ddelta(i, c);
        qdd(i) = qddm(i, c) / N - dddelta(i, c);
      }
      const model::JointVector rb = model::inverse_dynamics(robot, ws, q, qd, qdd);
      const model::ToolRegressor Y = model::tool_regressor(robot, ws, q, qd, qdd);
      // The springs' static deflection under gravity (the nominal links and the tool as far as
      // identified): the dynamic part would be differentiated twice more and feed back.
      const model::JointVector zero = model::JointVector::Zero();
      const model::JointVector static_load =
          model::gravity_torque(robot, ws, q) +
          model::tool_regressor(robot, ws, q, zero, zero) * theta.head<kToolParameters>();
      Eigen::Matrix<double, kJoints, kParams> A = Eigen::Matrix<double, kJoints, kParams>::Zero();
      for (int i = 0; i < kJoints; ++i) {
        const auto& j = joints[static_cast<std::size_t>(i)];
        const double N = j.gear_ratio;
        const double load_fric = j.load_damping * qd(i) + j.load_coulomb * std::tanh(qd(i) / kSignVelocity);
        load_torque(i, c) = static_load(i);
        y_all(i, c) = tau(i, c) - (rb(i) + load_fric) / N;
        A.block<1, kToolParameters>(i, 0) = Y.row(i) / N;
        A(i, kToolParameters + 3 * i) = qddm(i, c);
        A(i, kToolParameters + 3 * i + 1) = qdm(i, c);
        A(i, kToolParameters + 3 * i + 2) = std::tanh(qdm(i, c) / (N * kSignVelocity));
      }
      if (cu < lo || cu >= hi) continue;
      for (int i = 0; i < kJoints; ++i) {
        const double w2 = 1.0 / (sigma[static_cast<std::size_t>(i)] * sigma[static_cast<std::size_t>(i)] * spc);
        H.noalias() += w2 * A.row(i).transpose() * A.row(i);
        g.noalias() += w2 * A.row(i).transpose() * y_all(i, c);
      }
      rows.push_back(A);
    }
    for (int k = 0; k < kParams; ++k) {
      H(k, k) += 1.0 / (prior(k) * prior(k));
      g(k) += theta0(k) / (prior(k) * prior(k));
    }
    const Eigen::LDLT<Mat> ldlt(H);
    theta = ldlt.solve(g);
    cov = ldlt.solve(Mat::Identity());
    // Residuals → σ of the next pass; deflection from the load torque of this model.
    std::array<double, kJoints> ss{};
    for (std::size_t cu = lo; cu < hi; ++cu) {
      const auto c = static_cast<Eigen::Index>(cu);
      const model::JointVector yhat = rows[cu - lo] * theta;
      for (int i = 0; i < kJoints; ++i)
        ss[static_cast<std::size_t>(i)] += std::pow(y_all(i, c) - yhat(i), 2);
    }
    for (int i = 0; i < kJoints; ++i) {
      const auto u = static_cast<std::size_t>(i);
      sigma[u] = std::max(1e-9, std::sqrt(ss[u] / static_cast<double>(hi - lo)));
      id.joints[u].residual_rms_Nm = sigma[u];
      delta.row(i) = load_torque.row(i) / joints[u].stiffness;
    }
  }

  for (int k = 0; k < kToolParameters; ++k) {
    Estimate& e = id.tool[static_cast<std::size_t>(k)];
    e = {theta(k), theta0(k), std::sqrt(cov(k, k)), 0};
    e.determined = std::clamp(1.0 - e.sigma / prior(k), 0.0, 1.0);
  }
  for (int i = 0; i < kJoints; ++i) {
    JointEstimate& je = id.joints[static_cast<std::size_t>(i)];
    Estimate* out[3] = {&je.motor_inertia, &je.motor_damping, &je.motor_coulomb};
    for (int p = 0; p < 3; ++p) {
      const int k = kToolParameters + 3 * i + p;
      *out[p] = {theta(k), theta0(k), std::sqrt(cov(k, k)), 0};
      out[p]->determined = std::clamp(1.0 - out[p]->sigma / prior(k), 0.0, 1.0);
    }
  }
  const double m = theta(0);
  id.tool_mass_kg = m;
  if (m > 0) {
    const model::Vector3d h = theta.segment<3>(1);
    id.tool_com_m = h / m;
    // σ of c = h/m to first order: ∂c/∂h = 1/m, ∂c/∂m = −h/m².
    Eigen::Matrix<double, 3, 4> J;
    J.col(0) = -h / (m * m);
    J.rightCols<3>() = model::Matrix3d::Identity() / m;
    const Eigen::Matrix4d S = cov.topLeftCorner<4, 4>();
    id.tool_com_sigma_m = (J * S * J.transpose()).diagonal().cwiseSqrt();
    model::Matrix3d I;
    I << theta(4), theta(5), theta(6), theta(5), theta(7), theta(8), theta(6), theta(8), theta(9);
    const model::Vector3d c = id.tool_com_m;
    id.tool_inertia_C = I - m * (c.squaredNorm() * model::Matrix3d::Identity() - c * c.transpose());
  }
  return id;
}

std::string describe(const Identification& id, const config::RobotConfig& cfg) {
  std::ostringstream s;
  char buf[256];
  std::snprintf(buf, sizeof buf,
                "identification from %zu samples (trace sample %zu on), low-pass %.2f Hz, %.0f "
                "samples per correlation time; +- is 95 %%, 'determined' 1 - sigma/prior sigma\n",
                id.samples, id.first_sample, id.cutoff_hz, id.samples_per_correlation);
  s << buf;
  auto line = [&](const std::string& name, const Estimate& e, const char* unit) {
    std::snprintf(buf, sizeof buf, "  %-22s %12.5g +- %-10.3g (nominal %10.4g) %-9s determined %.2f\n",
                  name.c_str(), e.value, 1.96 * e.sigma, e.nominal, unit, e.determined);
    s << buf;
  };
  s << "tool (about the tool frame E's origin, axes of E):\n";
  for (int k = 0; k < model::kToolParameters; ++k)
    line(model::tool_parameter_name(k), id.tool[static_cast<std::size_t>(k)],
         k == 0 ? "kg" : (k < 4 ? "kg m" : "kg m^2"));
  std::snprintf(buf, sizeof buf,
                "  centre of mass [m]: %.4f %.4f %.4f  +- %.3g %.3g %.3g\n", id.tool_com_m.x(),
                id.tool_com_m.y(), id.tool_com_m.z(), 1.96 * id.tool_com_sigma_m.x(),
                1.96 * id.tool_com_sigma_m.y(), 1.96 * id.tool_com_sigma_m.z());
  s << buf;
  for (std::size_t i = 0; i < id.joints.size(); ++i) {
    const JointEstimate& j = id.joints[i];
    const std::string n = i < cfg.joints.size() ? cfg.joints[i].name : "?";
    std::snprintf(buf, sizeof buf, "joint %s (residual %.3g Nm rms of %.3g Nm):\n", n.c_str(),
                  j.residual_rms_Nm, j.torque_rms_Nm);
    s << buf;
    line("motor_inertia", j.motor_inertia, "kg m^2");
    line("motor_damping", j.motor_damping, "Nm s/rad");
    line("motor_coulomb", j.motor_coulomb, "Nm");
  }
  return s.str();
}

std::string variant_yaml(const Identification& id, const config::RobotConfig& cfg,
                         const std::string& base_path) {
  std::ostringstream s;
  char buf[640];
  s << "# Identified by `ilcan identify` (issue 18): a variant of " << base_path << ".\n"
    << "# Values +- 95 % in the comments; 'determined' 1 - posterior/prior sigma.\n"
    << "base: " << base_path << "\n";
  std::snprintf(buf, sizeof buf,
                "tool:  # at the tool frame E (tool0); inertia about the centre of mass, axes of E\n"
                "  mass_kg: %.6g  # +- %.3g, determined %.2f\n"
                "  com_m: [%.6g, %.6g, %.6g]  # +- %.3g %.3g %.3g\n"
                "  inertia_kg_m2: [%.6g, %.6g, %.6g, %.6g, %.6g, %.6g]  # xx xy xz yy yz zz\n",
                id.tool_mass_kg, 1.96 * id.tool[0].sigma, id.tool[0].determined, id.tool_com_m.x(),
                id.tool_com_m.y(), id.tool_com_m.z(), 1.96 * id.tool_com_sigma_m.x(),
                1.96 * id.tool_com_sigma_m.y(), 1.96 * id.tool_com_sigma_m.z(),
                id.tool_inertia_C(0, 0), id.tool_inertia_C(0, 1), id.tool_inertia_C(0, 2),
                id.tool_inertia_C(1, 1), id.tool_inertia_C(1, 2), id.tool_inertia_C(2, 2));
  s << buf << "joints:\n";
  for (std::size_t i = 0; i < id.joints.size() && i < cfg.joints.size(); ++i) {
    const JointEstimate& j = id.joints[i];
    std::snprintf(buf, sizeof buf,
                  "  %s: {motor_inertia: %.6g, motor_damping: %.6g, motor_coulomb: %.6g}"
                  "  # +- %.3g %.3g %.3g\n",
                  cfg.joints[i].name.c_str(), j.motor_inertia.value, j.motor_damping.value,
                  j.motor_coulomb.value, 1.96 * j.motor_inertia.sigma,
                  1.96 * j.motor_damping.sigma, 1.96 * j.motor_coulomb.sigma);
    s << buf;
  }
  return s.str();
}

}  // namespace ilcan::identification
