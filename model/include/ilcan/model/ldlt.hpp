// L D Lᵀ factorization and solve of a fixed 6×6 symmetric positive-definite matrix (a joint-space
// inertia M(q)), in place, no allocation, no square roots: the simulator's forward dynamics
// solves M q̈ = τ − h four times per RK4 substep.
//
// What limits a 6×6 factorization and solve is the chain of dependent operations (one division
// per column, each row's sum waiting for the previous row), not their number: the sums run in
// the order in which the entry computed last enters last, and RigidBodyDynamics::
// factored_mass_matrix_and_bias factors between its two passes so that the divisions overlap
// the bias pass. (Measured in the lockstep: LLᵀ with √ and 1/√ per column, solved after both
// passes, was ≈ 8 % of a run, its back substitution alone 2.6 %; see tests/bench_rt.)
#pragma once

#include "ilcan/model/types.hpp"

namespace ilcan::model {

//! M = L D Lᵀ in place, reading M's lower triangle: L's unit lower triangle below the diagonal,
//! 1/D on the diagonal, W = L D (W_ij = L_ij d_j) in the upper triangle. M must be positive
//! definite (a non-positive pivot gives non-finite entries, not an error).
inline void ldlt_in_place(JointMatrix& M) noexcept {
  for (int j = 0; j < kJoints; ++j) {
    double d = M(j, j);
    for (int k = 0; k < j; ++k) d -= M(j, k) * M(k, j);  // L_jk W_jk
    const double inv = 1.0 / d;
    M(j, j) = inv;
    for (int i = j + 1; i < kJoints; ++i) {
      double s = M(i, j);
      for (int k = 0; k < j; ++k) s -= M(i, k) * M(k, j);  // L_ik W_jk
      M(j, i) = s;                                         // W_ij
      M(i, j) = s * inv;                                   // L_ij
    }
  }
}

//! Solves L D Lᵀ x = b in place, LDLt from ldlt_in_place.
inline void ldlt_solve(const JointMatrix& LDLt, JointVector& b) noexcept {
  for (int i = 1; i < kJoints; ++i) {  // L y = b
    double s = b(i);
    for (int k = 0; k < i; ++k) s -= LDLt(i, k) * b(k);
    b(i) = s;
  }
  for (int i = 0; i < kJoints; ++i) b(i) *= LDLt(i, i);  // D z = y
  for (int i = kJoints - 1; i-- > 0;) {                  // Lᵀ x = z
    double s = b(i);
    for (int k = kJoints - 1; k > i; --k) s -= LDLt(k, i) * b(k);
    b(i) = s;
  }
}

}  // namespace ilcan::model
