// Elastic-joint parameters and the decoupled transfer functions of eq. (5).
#include "ilcan/model/elastic_joint.hpp"

#include <cmath>
#include <cstddef>
#include <numbers>
#include <stdexcept>
#include <string>

namespace ilcan::model {
namespace {

void require(bool ok, const config::JointConfig& j, const std::string& what, double found) {
  if (ok) return;
  std::string where = "joint '" + j.name + "'";
  if (j.line > 0) where += " (line " + std::to_string(j.line) + ")";
  throw std::invalid_argument(where + ": expected " + what + ", found " + std::to_string(found));
}

double hz(double w) { return w / (2.0 * std::numbers::pi); }

// Δ(s) of eq. (5).
Polynomial delta(const ElasticJoint& j) {
  const double N2 = j.gear_ratio * j.gear_ratio;
  const double Mm = j.motor_inertia;
  const double Mn = j.load_inertia;
  const double K = j.stiffness;
  const double DJ = j.joint_damping;
  const double Dl = j.load_damping;
  const double Dm = j.motor_damping;
  const double Jd = Mm * (DJ + Dl) + Mn * (DJ / N2 + Dm);
  const double Jk = Mm * K + Mn * K / N2 + (DJ + Dl) * Dm + DJ * Dl / N2;
  return {Mm * Mn, Jd, Jk, K * (Dm + Dl / N2), 0.0};
}

Mode lowest(const std::vector<Mode>& m) { return m.empty() ? Mode{} : m.front(); }

}  // namespace

ElasticJoint ElasticJoint::from_config(const config::JointConfig& c) {
  const config::ElasticParams& e = c.elastic;
  auto positive = [](double v) { return std::isfinite(v) && v > 0; };
  auto nonnegative = [](double v) { return std::isfinite(v) && v >= 0; };
  require(positive(c.gear_ratio), c, "gear_ratio > 0", c.gear_ratio);
  require(positive(e.motor_inertia), c, "elastic.motor_inertia > 0 kg m^2", e.motor_inertia);
  require(positive(e.load_inertia), c, "elastic.load_inertia > 0 kg m^2", e.load_inertia);
  require(positive(e.stiffness), c, "elastic.stiffness > 0 Nm/rad", e.stiffness);
  require(nonnegative(e.joint_damping), c, "elastic.joint_damping >= 0", e.joint_damping);
  require(nonnegative(e.load_damping), c, "elastic.load_damping >= 0", e.load_damping);
  require(nonnegative(e.motor_damping), c, "elastic.motor_damping >= 0", e.motor_damping);
  require(nonnegative(e.load_coulomb), c, "elastic.load_coulomb >= 0", e.load_coulomb);
  require(nonnegative(e.motor_coulomb), c, "elastic.motor_coulomb >= 0", e.motor_coulomb);
  ElasticJoint j;
  j.gear_ratio = c.gear_ratio;
  j.motor_inertia = e.motor_inertia;
  j.load_inertia = e.load_inertia;
  j.stiffness = e.stiffness;
  j.joint_damping = e.joint_damping;
  j.load_damping = e.load_damping;
  j.motor_damping = e.motor_damping;
  j.load_coulomb = e.load_coulomb;
  j.motor_coulomb = e.motor_coulomb;
  return j;
}

double ElasticJoint::anti_resonance_hz() const noexcept {
  return hz(std::sqrt(stiffness / load_inertia));
}

double ElasticJoint::resonance_hz() const noexcept {
  const double N2 = gear_ratio * gear_ratio;
  return hz(std::sqrt(stiffness * (1.0 / load_inertia + 1.0 / (N2 * motor_inertia))));
}

double ElasticJoint::rigid_inertia_motor_side() const noexcept {
  return motor_inertia + load_inertia / (gear_ratio * gear_ratio);
}

double ElasticJoint::rigid_damping_motor_side() const noexcept {
  return motor_damping + load_damping / (gear_ratio * gear_ratio);
}

std::array<ElasticJoint, kJoints> elastic_joints(const config::RobotConfig& cfg) {
  if (cfg.joints.size() != static_cast<std::size_t>(kJoints)) {
    throw std::invalid_argument(cfg.source + ": expected " + std::to_string(kJoints) +
                                " joints, found " + std::to_string(cfg.joints.size()));
  }
  std::array<ElasticJoint, kJoints> out{};
  for (std::size_t i = 0; i < out.size(); ++i) out[i] = ElasticJoint::from_config(cfg.joints[i]);
  return out;
}

TransferFunction P_mu(const ElasticJoint& j) {
  return {{j.load_inertia, j.joint_damping + j.load_damping, j.stiffness}, delta(j)};
}

TransferFunction P_lu(const ElasticJoint& j) {
  return {{j.joint_damping, j.stiffness}, poly::scale(delta(j), j.gear_ratio)};
}

TransferFunction P_md(const ElasticJoint& j) { return P_lu(j); }

TransferFunction P_ld(const ElasticJoint& j) {
  const double N2 = j.gear_ratio * j.gear_ratio;
  return {{j.motor_inertia, j.motor_damping + j.joint_damping / N2, j.stiffness / N2}, delta(j)};
}

DecoupledJoint decoupled_model(const ElasticJoint& j) {
  return {P_mu(j), P_lu(j), P_md(j), P_ld(j)};
}

DiscreteDecoupledJoint discretize(const DecoupledJoint& m, double period_s, Discretization method) {
  return {discretize(m.P_mu, period_s, method), discretize(m.P_lu, period_s, method),
          discretize(m.P_md, period_s, method), discretize(m.P_ld, period_s, method)};
}

Mode anti_resonance(const TransferFunction& p_mu) { return lowest(modes(p_mu.zeros())); }

Mode resonance(const TransferFunction& g) { return lowest(modes(g.poles())); }

}  // namespace ilcan::model
