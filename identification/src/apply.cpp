// The identified model (apply.hpp).
#include "ilcan/identification/apply.hpp"

#include <Eigen/Eigenvalues>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "ilcan/model/dynamics.hpp"

namespace ilcan::identification {
namespace {

model::ImuMounting imu_of(const config::RobotConfig& cfg) {
  model::ImuMounting imu;
  if (cfg.imu) {
    imu.p_ES = {cfg.imu->p_ES[0], cfg.imu->p_ES[1], cfg.imu->p_ES[2]};
    imu.rpy_ES = {cfg.imu->rpy_ES[0], cfg.imu->rpy_ES[1], cfg.imu->rpy_ES[2]};
  }
  return imu;
}

}  // namespace

model::RobotModel IdentifiedModel::robot() const {
  return model::RobotModel::from_urdf_string(urdf_xml, cfg.urdf + " (identified tool)", imu_of(cfg));
}

IdentifiedModel apply_identification(const config::RobotConfig& cfg, const Identification& id,
                                     const model::JointVector& q0) {
  IdentifiedModel out;
  out.cfg = cfg;
  std::ifstream f(cfg.urdf);
  if (!f) throw std::runtime_error("apply_identification: cannot read the URDF " + cfg.urdf);
  std::stringstream ss;
  ss << f.rdbuf();
  const std::string xml = ss.str();
  const model::ChainEnds ends;
  const std::string bare = "<link name=\"" + ends.tip_link + "\"/>";
  const auto at = xml.find(bare);
  if (at == std::string::npos)
    throw std::runtime_error("apply_identification: " + cfg.urdf + " has no empty tip link '" +
                             bare + "' to carry the tool (an inertial there would be counted twice)");
  double mass = std::max(0.0, id.tool_mass_kg);
  if (id.tool_mass_kg < 0) out.notes.push_back("tool mass < 0 identified: 0 applied");
  model::Matrix3d I = id.tool_inertia_C;
  const Eigen::SelfAdjointEigenSolver<model::Matrix3d> eig(I);
  const model::Vector3d pm = eig.eigenvalues();  // ascending
  if (mass == 0 || pm(0) <= 0 || pm(2) > pm(0) + pm(1)) {
    if (mass > 0)
      out.notes.push_back("tool inertia about its centre of mass not physical (principal moments "
                          "> 0, each <= the sum of the others): a point mass applied");
    I.setZero();
  }
  // A centre-of-mass coordinate within its 95 % confidence of E's origin is not significant:
  // 0 is applied (an offset the run cannot tell from 0 would add a gravity torque of its own).
  model::Vector3d c = mass > 0 ? id.tool_com_m : model::Vector3d::Zero();
  for (int k = 0; k < 3; ++k) {
    if (c(k) != 0 && std::abs(c(k)) <= 1.96 * id.tool_com_sigma_m(k)) {
      out.notes.push_back(std::string("tool centre of mass ") + "xyz"[k] + " = " +
                          std::to_string(c(k)) + " m within its 95 % confidence of 0: 0 applied");
      c(k) = 0;
    }
  }
  char buf[600];
  std::snprintf(buf, sizeof buf,
                "<link name=\"%s\"><inertial><origin xyz=\"%.9g %.9g %.9g\" rpy=\"0 0 0\"/>"
                "<mass value=\"%.9g\"/><inertia ixx=\"%.9g\" ixy=\"%.9g\" ixz=\"%.9g\" iyy=\"%.9g\" "
                "iyz=\"%.9g\" izz=\"%.9g\"/></inertial></link>",
                ends.tip_link.c_str(), c.x(), c.y(), c.z(), std::max(mass, 1e-9), I(0, 0), I(0, 1),
                I(0, 2), I(1, 1), I(1, 2), I(2, 2));
  out.urdf_xml = xml;
  out.urdf_xml.replace(at, bare.size(), buf);

  // M_n + the tool's share of M(q0).
  const model::RobotModel plain = model::RobotModel::from_config(cfg);
  const model::RobotModel tool = out.robot();
  model::ModelWorkspace wp(plain), wt(tool);
  const model::JointMatrix dM = model::mass_matrix(tool, wt, q0) - model::mass_matrix(plain, wp, q0);
  for (std::size_t i = 0; i < out.cfg.joints.size() && i < id.joints.size(); ++i) {
    config::ElasticParams& e = out.cfg.joints[i].elastic;
    const JointEstimate& j = id.joints[i];
    e.load_inertia += dM(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(i));
    const double m_floor = 0.1 * e.motor_inertia;
    if (j.motor_inertia.value < m_floor)
      out.notes.push_back("joint " + cfg.joints[i].name + ": M_m below a tenth of the configured: " +
                          "raised to it");
    e.motor_inertia = std::max(j.motor_inertia.value, m_floor);
    if (j.motor_damping.value < 0 || j.motor_coulomb.value < 0)
      out.notes.push_back("joint " + cfg.joints[i].name + ": a negative friction identified: 0 applied");
    e.motor_damping = std::max(0.0, j.motor_damping.value);
    e.motor_coulomb = std::max(0.0, j.motor_coulomb.value);
  }
  return out;
}

}  // namespace ilcan::identification
