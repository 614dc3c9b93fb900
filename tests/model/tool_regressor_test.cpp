// The tool regressor against KDL's inverse dynamics: the shipped URDF with a tool link of
// known mass, centre of mass and (rotated, full) inertia at tool0 must need exactly
// Y(q, q̇, q̈) π more torque than the URDF without it, at random states.
#include "ilcan/model/tool_regressor.hpp"

#include <gtest/gtest.h>

#include <fstream>
#include <random>
#include <sstream>
#include <string>

#include "ilcan/model/dynamics.hpp"
#include "model_test_util.hpp"

namespace ilcan::model {
namespace {

std::string read(const std::string& path) {
  std::ifstream f(path);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

TEST(ToolRegressor, IsTheTorqueOfATool) {
  const std::string urdf = read(testing::source_path("config/m16ib20.urdf"));
  const std::string bare = "<link name=\"tool0\"/>";
  ASSERT_NE(urdf.find(bare), std::string::npos);
  // mass 3.5 kg, c = (0.04, -0.02, 0.11) m, principal inertia rotated by rpy (0.3, -0.2, 0.5)
  const std::string tool =
      "<link name=\"tool0\"><inertial><origin xyz=\"0.04 -0.02 0.11\" rpy=\"0.3 -0.2 0.5\"/>"
      "<mass value=\"3.5\"/><inertia ixx=\"0.02\" ixy=\"0\" ixz=\"0\" iyy=\"0.035\" iyz=\"0\" "
      "izz=\"0.05\"/></inertial></link>";
  std::string with = urdf;
  with.replace(with.find(bare), bare.size(), tool);
  const RobotModel plain = RobotModel::from_urdf_string(urdf, "plain");
  const RobotModel carrying = RobotModel::from_urdf_string(with, "with tool");
  ModelWorkspace wp(plain), wc(carrying);

  const Matrix3d R = (Eigen::AngleAxisd(0.5, Vector3d::UnitZ()) *
                      Eigen::AngleAxisd(-0.2, Vector3d::UnitY()) *
                      Eigen::AngleAxisd(0.3, Vector3d::UnitX()))
                         .toRotationMatrix();
  const Matrix3d I_C = R * Vector3d(0.02, 0.035, 0.05).asDiagonal() * R.transpose();
  const ToolParameters pi = tool_parameters(3.5, Vector3d(0.04, -0.02, 0.11), I_C);

  auto rng = testing::rng(18);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int trial = 0; trial < 20; ++trial) {
    JointVector q, qd, qdd;
    for (int i = 0; i < kJoints; ++i) {
      q(i) = 1.2 * u(rng);
      qd(i) = 2.0 * u(rng);
      qdd(i) = 10.0 * u(rng);
    }
    const JointVector extra = inverse_dynamics(carrying, wc, q, qd, qdd) -
                              inverse_dynamics(plain, wp, q, qd, qdd);
    const JointVector y = tool_regressor(plain, wp, q, qd, qdd) * pi;
    for (int i = 0; i < kJoints; ++i)
      EXPECT_NEAR(y(i), extra(i), 1e-9 * (1.0 + std::abs(extra(i)))) << "joint " << i + 1 << " trial " << trial;
  }
  EXPECT_STREQ(tool_parameter_name(0), "m");
  EXPECT_STREQ(tool_parameter_name(9), "I_zz");
}

}  // namespace
}  // namespace ilcan::model
