// The estimator's diagnostics as a JSON object, for `ilcan estimate --report` and the study's
// results.json ("estimation" → "estimator"): per joint the EM result (iterations, converged,
// log-likelihood, Q, R, x̂_1, P_1, the coloured model's σ_a and σ_e), the fitted terms (input
// bias, compliance θ, rejected, fit residual), which IDK form; for the run the IMU latency
// (estimated, compensated), the rest-phase and fitted IMU biases, the KKF model, the IDK
// conditioning and the times. Non-finite numbers are written as null.
#pragma once

#include <string>

#include "ilcan/estimation/load_estimator.hpp"

namespace ilcan::estimation {

//! One JSON object (no trailing newline), keys as in the file comment; with_timing false leaves
//! out the wall time (time_ms), so that the same input gives the same text.
[[nodiscard]] std::string estimator_report_json(const EstimatorResult& result,
                                                const EstimatorOptions& options,
                                                bool with_timing = true);

}  // namespace ilcan::estimation
