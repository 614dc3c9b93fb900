// URDF → KDL: the shipped robot's kinematics and limits against facts.md, a synthetic arm
// against an independent Eigen forward kinematics, and every refusal with its message.
#include "ilcan/model/robot_model.hpp"

#include <gtest/gtest.h>

#include <kdl/chain.hpp>
#include <numbers>
#include <stdexcept>
#include <string>

#include "ilcan/model/kinematics.hpp"
#include "model_test_util.hpp"

namespace ilcan::model {
namespace {

using testing::m16ib20;

std::string error_of(const std::string& xml, const ChainEnds& ends = {}) {
  try {
    (void)RobotModel::from_urdf_string(xml, "robot.urdf", {}, ends);
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  ADD_FAILURE() << "expected a refusal";
  return {};
}

TEST(RobotModel, ShippedUrdfHasTheM16ib20Joints) {
  const RobotModel& m = m16ib20();
  EXPECT_EQ(m.chain().getNrOfJoints(), 6U);
  EXPECT_EQ(m.chain().getNrOfSegments(), 7U);  // six links + the fixed tool0
  ASSERT_EQ(m.bodies().size(), 7U);
  EXPECT_EQ(m.bodies().back().name, "tool0");
  EXPECT_EQ(m.bodies().back().mass, 0.0);
  // facts.md: limits [rad] and velocity limits [rad/s].
  const double lower[6] = {-2.9671, -1.5708, -2.9671, -3.4907, -2.4435, -7.854};
  const double upper[6] = {2.9671, 2.7925, 5.0615, 3.4907, 2.4435, 7.854};
  const double vel[6] = {2.8798, 2.8798, 3.0543, 6.1087, 5.9341, 9.0757};
  double mass = 0;
  for (std::size_t i = 0; i < 6; ++i) {
    EXPECT_EQ(m.joint_names()[i], "joint_" + std::to_string(i + 1));
    EXPECT_DOUBLE_EQ(m.limits()[i].lower, lower[i]);
    EXPECT_DOUBLE_EQ(m.limits()[i].upper, upper[i]);
    EXPECT_DOUBLE_EQ(m.limits()[i].velocity, vel[i]);
    EXPECT_EQ(m.body_of_joint(i), i);
    mass += m.bodies()[i].mass;
  }
  EXPECT_DOUBLE_EQ(mass, 55 + 35 + 30 + 15 + 5 + 1);  // the moving links of the URDF
  EXPECT_TRUE(m.within_limits(JointVector::Zero()));
  JointVector q = JointVector::Zero();
  q(1) = 2.8;
  EXPECT_FALSE(m.within_limits(q));
}

TEST(RobotModel, ForwardKinematicsAtTheTwoReferencePostures) {
  const RobotModel& m = m16ib20();
  ModelWorkspace ws(m);
  const Isometry3d X0 = pose_WE(m, ws, JointVector::Zero());
  EXPECT_LT((X0.translation() - Vector3d(0.99, 0, 1.395)).norm(), 1e-12);
  EXPECT_LT((X0.linear() - Matrix3d::Identity()).norm(), 1e-12);

  JointVector q = JointVector::Zero();
  q(4) = -std::numbers::pi / 2;
  const Isometry3d X = pose_WE(m, ws, q);
  EXPECT_LT((X.translation() - Vector3d(0.89, 0, 1.295)).norm(), 1e-12);
  // Tool pointing down: tool0's x axis (out of the flange) along −z_W, y unchanged.
  EXPECT_LT((X.linear().col(0) - Vector3d(0, 0, -1)).norm(), 1e-12);
  EXPECT_LT((X.linear().col(1) - Vector3d(0, 1, 0)).norm(), 1e-12);
}

TEST(RobotModel, ImuMountingComesFromTheConfig) {
  const RobotModel& m = m16ib20();
  ModelWorkspace ws(m);
  // default.yaml: 5 cm along tool0's x, no rotation.
  EXPECT_LT((m.X_ES().translation() - Vector3d(0.05, 0, 0)).norm(), 1e-15);
  JointVector q = JointVector::Zero();
  q(4) = -std::numbers::pi / 2;
  const Isometry3d X_WS = pose_WS(m, ws, q);
  EXPECT_LT((X_WS.translation() - Vector3d(0.89, 0, 1.245)).norm(), 1e-12);
}

TEST(RobotModel, ImuMountingRollPitchYawIsZYX) {
  ImuMounting mount;
  mount.p_ES = {0.1, -0.2, 0.3};
  mount.rpy_ES = {0.3, -0.4, 1.1};
  const Isometry3d X = mount.pose();
  EXPECT_LT((X.linear() - testing::rpy(0.3, -0.4, 1.1)).norm(), 1e-15);
  EXPECT_LT((X.translation() - mount.p_ES).norm(), 0.0 + 1e-15);
}

TEST(RobotModel, SyntheticArmMatchesAnIndependentForwardKinematics) {
  const auto arm = testing::synthetic_arm();
  ImuMounting mount;
  mount.p_ES = {0.03, -0.02, 0.08};
  mount.rpy_ES = {0.5, 0.1, -0.3};
  const RobotModel m =
      RobotModel::from_urdf_string(testing::urdf_of(arm), "synth", mount, {"base", "tool"});
  ASSERT_EQ(m.bodies().size(), arm.size());
  EXPECT_EQ(m.body_of_joint(2), 3U);  // a2b sits between s2 and s3
  ModelWorkspace ws(m);
  auto g = testing::rng(1);
  for (std::uint64_t c = 0; c < testing::cases(); ++c) {
    const JointVector q = testing::random_q(m, g);
    const auto X = testing::synthetic_poses(arm, q);
    for (std::size_t b = 0; b < arm.size(); ++b) {
      const Isometry3d X_WL = pose_WL(m, ws, q, b);
      ASSERT_LT((X_WL.matrix() - X[b].matrix()).norm(), 1e-12)
          << "body " << b << " q " << q.transpose();
    }
    ASSERT_LT((pose_WE(m, ws, q).matrix() - X.back().matrix()).norm(), 1e-12);
    ASSERT_LT((pose_WS(m, ws, q).matrix() - (X.back() * mount.pose()).matrix()).norm(), 1e-12);
  }
}

TEST(RobotModel, InertialsAreRotatedIntoTheLinkFrame) {
  const auto arm = testing::synthetic_arm();
  const RobotModel m =
      RobotModel::from_urdf_string(testing::urdf_of(arm), "synth", {}, {"base", "tool"});
  for (std::size_t b = 0; b < arm.size(); ++b) {
    EXPECT_DOUBLE_EQ(m.bodies()[b].mass, arm[b].mass);
    EXPECT_LT((m.bodies()[b].p_LC - arm[b].com).norm(), 1e-15);
    EXPECT_LT((m.bodies()[b].I_C_L - testing::inertia_in_body_frame(arm[b])).norm(), 1e-14);
  }
}

TEST(RobotModel, CopiesShareTheChainAndWorkspacesFollowIt) {
  const RobotModel a = m16ib20();  // NOLINT(performance-unnecessary-copy-initialization)
  const RobotModel b = a;          // NOLINT(performance-unnecessary-copy-initialization)
  ModelWorkspace ws(a);
  EXPECT_TRUE(ws.belongs_to(b));
  const RobotModel other = RobotModel::from_urdf_file(testing::source_path("config/m16ib20.urdf"));
  EXPECT_FALSE(ws.belongs_to(other));
  ModelWorkspace moved(std::move(ws));
  EXPECT_TRUE(moved.belongs_to(a));
  EXPECT_LT(
      (pose_WE(a, moved, JointVector::Zero()).translation() - Vector3d(0.99, 0, 1.395)).norm(),
      1e-12);
}

TEST(RobotModel, RefusesWhatIsNotAUsableChain) {
  const std::string good = testing::urdf_of(testing::synthetic_arm());
  EXPECT_NE(error_of("<robot"), "");
  EXPECT_NE(error_of("<robot").find("robot.urdf: not a valid URDF"), std::string::npos);
  EXPECT_NE(error_of(good).find("no link 'base_link'"), std::string::npos);
  EXPECT_NE(error_of(good, {"base", "tool0"}).find("no link 'tool0'"), std::string::npos);
  EXPECT_NE(error_of(good, {"a3", "a1"}).find("link 'a1' is not below 'a3'"), std::string::npos);
  // Five movable joints: stop at a6's parent.
  EXPECT_NE(error_of(good, {"base", "a5"})
                .find("expected 6 movable joints from 'base' to 'a5', "
                      "found 5"),
            std::string::npos);
  std::string floating = good;
  floating.replace(floating.find("type=\"revolute\""), 15, "type=\"floating\"");
  EXPECT_NE(error_of(floating, {"base", "tool"}).find("joint 's1': expected a revolute"),
            std::string::npos);
  std::string bad_inertia = good;
  const auto at = bad_inertia.find("ixx=\"");
  bad_inertia.replace(at, 5, "ixx=\"100");  // prepends digits: breaks the triangle inequality
  EXPECT_NE(error_of(bad_inertia, {"base", "tool"}).find("link 'a1': expected a physical inertia"),
            std::string::npos);
  try {
    (void)RobotModel::from_urdf_file("/nonexistent/robot.urdf");
    ADD_FAILURE();
  } catch (const std::runtime_error& e) {
    EXPECT_STREQ(e.what(),
                 "/nonexistent/robot.urdf: cannot open the URDF file: No such file or directory");
  }
}

// Issue 15, item 7: urdfdom warns about `<mass value="nan"/>` and drops the link's inertial;
// that went on with a massless link (feedforward 0.8 Nm off) and exit 0. Every urdfdom warning
// is an error now, and an <inertial> that is all zeros is not a body.
TEST(RobotModel, AnInertialUrdfdomDropsOrAZeroOneIsAnError) {
  const std::string good = testing::urdf_of(testing::synthetic_arm());
  const ChainEnds ends{"base", "tool"};
  EXPECT_NO_THROW((void)RobotModel::from_urdf_string(good, "robot.urdf", {}, ends));
  const auto mass_at = good.find("<mass value=\"");
  ASSERT_NE(mass_at, std::string::npos);
  const auto mass_end = good.find('"', mass_at + 13);
  const auto with_mass = [&](const std::string& v) {
    std::string x = good;
    x.replace(mass_at + 13, mass_end - (mass_at + 13), v);
    return x;
  };
  for (const char* v : {"nan", "inf", "12kg"}) {
    const std::string e = error_of(with_mass(v), ends);
    EXPECT_NE(e.find("robot.urdf: "), std::string::npos) << v << ": " << e;
    EXPECT_NE(e.find("urdfdom"), std::string::npos) << v << ": " << e;
  }
  EXPECT_NE(error_of(with_mass("0"), ends).find("link 'a1': expected a finite mass > 0 kg"),
            std::string::npos)
      << error_of(with_mass("0"), ends);
  EXPECT_NE(error_of(with_mass("-3"), ends).find("expected a finite mass > 0 kg"), std::string::npos);
  // A mass with a zero inertia: a point is no link of a robot.
  std::string zero_inertia = good;
  const auto in_at = zero_inertia.find("<inertia ");
  zero_inertia.replace(in_at, zero_inertia.find("/>", in_at) - in_at,
                       "<inertia ixx=\"0\" ixy=\"0\" ixz=\"0\" iyy=\"0\" iyz=\"0\" izz=\"0\"");
  EXPECT_NE(error_of(zero_inertia, ends).find("link 'a1': expected a physical inertia (principal "
                                              "moments > 0"),
            std::string::npos)
      << error_of(zero_inertia, ends);
}

}  // namespace
}  // namespace ilcan::model
