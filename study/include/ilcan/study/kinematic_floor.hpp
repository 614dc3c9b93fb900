// The robot's absolute inaccuracy inside the study's TCP figures (issue 17, kinematics).
//
// The study scores the tracker's true TCP against the NOMINAL model's forward kinematics: of
// q_d for tcp_rms_mm, of the estimated joints for kkf_tcp_rms_mm and motor_tcp_rms_mm. When
// the true robot's joint origins differ from the URDF (`--realism real`), perfect joint
// tracking and a perfect joint estimate still leave |FK_true(q) − FK_nominal(q)|, which no
// joint-space learning or estimator can remove. This file measures that floor, and the same
// figures scored against the TRUE kinematics (what joint space can still act on). It uses the
// simulator's truth and is for scoring and reporting only, never for learning or estimation.
#pragma once

#include "ilcan/model/joint_trajectory.hpp"
#include "ilcan/model/robot_model.hpp"

namespace ilcan::study {

//! RMS over the columns of q of |FK_truth(q_j) − FK_nominal(q_j)| (flange E) [mm].
//! @throws std::invalid_argument if q has no column.
[[nodiscard]] double kinematic_floor_rms_mm(const model::RobotModel& nominal,
                                            const model::RobotModel& truth,
                                            const model::JointSeries& q);

//! RMS over the columns of |FK_m(q_j) − p_j| (flange E) [mm]: joints q scored against the
//! measured positions p (3 × M) through the kinematics of m.
//! @throws std::invalid_argument if q and p differ in columns or have none.
[[nodiscard]] double tcp_rms_through_mm(const model::RobotModel& m, const model::JointSeries& q,
                                        const model::PointSeries& p);

}  // namespace ilcan::study
