// CSV file of a load-side estimate, for plots and for the learning step.
//
// One header line, then one line per sample:
//   t_s, q_l_1..6 [rad], qd_l_1..6 [rad/s], qdd_l_1..6 [rad/s²],
//   p_WE_x, p_WE_y, p_WE_z [m], p_WE_rough_x, p_WE_rough_y, p_WE_rough_z [m],
//   q_l_rough_1..6 [rad] (eq. 35, the motor-only estimate)
// Numbers are written in the shortest form that reads back to the same double.
#pragma once

#include <string>

#include "ilcan/estimation/load_estimator.hpp"

namespace ilcan::estimation {

//! Writes `result` to `path` atomically: a temporary file beside it, then rename.
//! @throws std::runtime_error naming the path when the file cannot be written or renamed;
//!         std::invalid_argument when the result's series differ in length.
void write_estimate_csv(const std::string& path, const EstimatorResult& result);

}  // namespace ilcan::estimation
