// An identification turned into the model the learning uses (issue 18): the configuration with
// each joint's identified motor-side parameters and its nominal load inertia M_n raised by the
// tool's share of M(q0), and the URDF with the tool as the inertial of the chain's tip link.
// What a physical body cannot have is not applied: a negative friction becomes 0, a motor
// inertia below a tenth of the configured one is raised to it, a tool inertia about the centre
// of mass that is not physical is replaced by 0 (a point mass), and a centre-of-mass coordinate
// within its 95 % confidence of 0 is taken as 0, each named in `notes`. The simulator's truth is never used.
#pragma once

#include <string>
#include <vector>

#include "ilcan/config/robot_config.hpp"
#include "ilcan/identification/identify.hpp"
#include "ilcan/model/robot_model.hpp"

namespace ilcan::identification {

struct IdentifiedModel {
  config::RobotConfig cfg;        //!< the configuration with the identified values
  std::string urdf_xml;           //!< the URDF with the tool at the tip link
  std::vector<std::string> notes; //!< what was not applied as identified, and why
  //! The rigid-body model of urdf_xml with cfg's IMU mounting.
  [[nodiscard]] model::RobotModel robot() const;
};

//! @param q0  posture of M_n (the home posture of the configuration's M_n) [rad]
//! @throws std::runtime_error when the URDF cannot be read or its tip link already has an
//!         inertial (the tool would be counted twice).
[[nodiscard]] IdentifiedModel apply_identification(const config::RobotConfig& cfg,
                                                   const Identification& id,
                                                   const model::JointVector& q0);

}  // namespace ilcan::identification
