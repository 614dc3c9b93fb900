// The kinematic floor of the study's TCP figures (study/kinematic_floor.hpp): a true robot
// whose first joint origin is moved by d has the floor |d| at every posture, whatever the
// joints; the TCP scored through the true kinematics removes it.
#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>
#include <string>

#include "ilcan/config/robot_config.hpp"
#include "ilcan/model/kinematics.hpp"
#include "ilcan/model/robot_model.hpp"
#include "ilcan/study/kinematic_floor.hpp"

using namespace ilcan;

namespace {

const config::RobotConfig& cfg() {
  static const config::RobotConfig c =
      config::load_robot_config(std::string(ILCAN_SOURCE_DIR) + "/config/default.yaml");
  return c;
}

model::JointSeries postures() {
  model::JointSeries q(model::kJoints, 5);
  for (Eigen::Index j = 0; j < q.cols(); ++j)
    for (int i = 0; i < model::kJoints; ++i)
      q(i, j) = 0.3 * std::sin(1.0 + static_cast<double>(i) + 0.7 * static_cast<double>(j));
  return q;
}

}  // namespace

TEST(KinematicFloor, AMovedBaseJointIsItsOffsetEverywhere) {
  const model::RobotModel nominal = model::RobotModel::from_config(cfg());
  model::ModelEdits e;
  e.joint_origin_offset_m[0] = model::Vector3d(0.3e-3, -0.4e-3, 0.0);  // |d| = 0.5 mm
  const model::RobotModel truth = model::RobotModel::from_config(cfg(), e);
  const model::JointSeries q = postures();
  EXPECT_NEAR(study::kinematic_floor_rms_mm(nominal, truth, q), 0.5, 1e-9);
  EXPECT_EQ(study::kinematic_floor_rms_mm(nominal, nominal, q), 0.0);
  // A wrist origin moved: a pure translation of an origin moves everything after it by it, in
  // a frame that turns with the joints before it: the floor is |d| too.
  model::ModelEdits w;
  w.joint_origin_offset_m[4] = model::Vector3d(0.0, 0.0, 1e-3);
  const double f = study::kinematic_floor_rms_mm(nominal, model::RobotModel::from_config(cfg(), w), q);
  EXPECT_NEAR(f, 1.0, 1e-9);

  // The true tracker positions of q: 0 through the true kinematics, the floor through the
  // nominal ones.
  model::PointSeries p(3, q.cols());
  model::ModelWorkspace wt(truth);
  for (Eigen::Index j = 0; j < q.cols(); ++j) {
    const model::JointVector qj = q.col(j);
    p.col(j) = model::pose_WE(truth, wt, qj).translation();
  }
  EXPECT_NEAR(study::tcp_rms_through_mm(truth, q, p), 0.0, 1e-9);
  EXPECT_NEAR(study::tcp_rms_through_mm(nominal, q, p), 0.5, 1e-9);
  EXPECT_THROW((void)study::tcp_rms_through_mm(nominal, q, model::PointSeries(3, 2)),
               std::invalid_argument);
  EXPECT_THROW((void)study::kinematic_floor_rms_mm(nominal, truth, model::JointSeries(6, 0)),
               std::invalid_argument);
}
