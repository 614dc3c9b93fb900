// The kinematic floor of the study's TCP figures (kinematic_floor.hpp).
#include "ilcan/study/kinematic_floor.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

#include "ilcan/model/kinematics.hpp"

namespace ilcan::study {

namespace {

void check_joints(const model::JointSeries& q, const char* what) {
  if (q.cols() == 0)
    throw std::invalid_argument(std::string(what) + ": expected at least one sample, found none");
}

}  // namespace

double kinematic_floor_rms_mm(const model::RobotModel& nominal, const model::RobotModel& truth,
                              const model::JointSeries& q) {
  check_joints(q, "kinematic floor");
  model::ModelWorkspace wn(nominal), wt(truth);
  double sq = 0;
  for (Eigen::Index j = 0; j < q.cols(); ++j) {
    const model::JointVector qj = q.col(j);
    sq += (model::pose_WE(truth, wt, qj).translation() - model::pose_WE(nominal, wn, qj).translation())
              .squaredNorm();
  }
  return 1e3 * std::sqrt(sq / static_cast<double>(q.cols()));
}

double tcp_rms_through_mm(const model::RobotModel& m, const model::JointSeries& q,
                          const model::PointSeries& p) {
  check_joints(q, "TCP rms");
  if (p.rows() != 3 || p.cols() != q.cols())
    throw std::invalid_argument("TCP rms: expected 3 × " + std::to_string(q.cols()) +
                                " positions, found " + std::to_string(p.rows()) + " × " +
                                std::to_string(p.cols()));
  model::ModelWorkspace ws(m);
  double sq = 0;
  for (Eigen::Index j = 0; j < q.cols(); ++j) {
    const model::JointVector qj = q.col(j);
    sq += (model::pose_WE(m, ws, qj).translation() - p.col(j)).squaredNorm();
  }
  return 1e3 * std::sqrt(sq / static_cast<double>(q.cols()));
}

}  // namespace ilcan::study
