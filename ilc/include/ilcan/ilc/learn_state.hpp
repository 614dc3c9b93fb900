// What the learning remembers between runs: the history the gains of eq. (31) need and the
// best iteration for the divergence guard. A small YAML file, written atomically.
//
//   # ilcan learn state
//   format_version: 1
//   setting: RefILC(L)+TrqILC(L)
//   iteration: 3            # next run k to learn from
//   joints:
//     - {gamma_u: 0.6, gamma_r: 0.41, ep_norm2: 0.0123, e0_inf: 0.0021, best_rms: 0.0003,
//        best_iteration: 2}
//     ...  (exactly kJoints entries)
#pragma once

#include <array>
#include <cstdint>
#include <limits>
#include <optional>
#include <stdexcept>
#include <string>

#include "ilcan/control/tables.hpp"
#include "ilcan/ilc/learning.hpp"
#include "ilcan/model/types.hpp"

namespace ilcan::ilc {

inline constexpr int kLearnStateFormatVersion = 1;  //!< the version this code reads and writes

//! History of one joint.
struct JointLearnState {
  double gamma_u = kInitialGains.gamma_u;  //!< γ_u,k−1 of the last learn step [1]
  double gamma_r = kInitialGains.gamma_r;  //!< γ_r,k−1 of the last learn step [1]
  double ep_norm2 = 0;  //!< ‖e_p,k−1‖₂ of the last run (sum over samples, not RMS) [rad/s² or rad/s]
  double e0_inf = 0;    //!< ‖e_0‖∞ of the initial run [rad]
  double best_rms = std::numeric_limits<double>::infinity();  //!< smallest RMS tracking error [rad]
  std::uint32_t best_iteration = 0;  //!< run in which best_rms was seen
};

//! State of a learning sequence.
struct LearnState {
  Setting setting = Setting::kHybridLoad;  //!< the sequence's setting (fixed once started)
  std::uint32_t iteration = 0;  //!< the run k the next learn step learns from (0 = initial run)
  std::array<JointLearnState, model::kJoints> joints{};  //!< per joint
};

//! Fresh state for a setting (iteration 0, gains (31) initial).
[[nodiscard]] LearnState initial_learn_state(Setting s);

//! Problems reading a state file: what() names the file, the key and what was expected.
class LearnStateError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

//! Writes atomically (io::write_file_atomically). `ilcan learn` does not need it: the tables
//! carry their state (learn_state_of); the study keeps a copy per run for reading.
//! @throws std::system_error naming the path, the step and strerror.
void write_learn_state(const std::string& path, const LearnState& state);
//! Reads a state file. @throws LearnStateError for an unreadable file, bad YAML, a missing or
//! unknown key, a wrong joint count or a value out of range.
[[nodiscard]] LearnState read_learn_state(const std::string& path);
//! The YAML text of a state, and its parse (`source` names it in messages).
[[nodiscard]] std::string format_learn_state(const LearnState& state);
[[nodiscard]] LearnState parse_learn_state(const std::string& text, const std::string& source);

//! The state as one line of flow YAML, for the tables header's `learn_state` key: the tables
//! and the state they continue from are then one file, written by one rename.
[[nodiscard]] std::string format_learn_state_line(const LearnState& state);
//! The state a tables file carries (its `learn_state` header key), or nullopt when it has none
//! (iteration-0 tables, or tables written before the key existed). Messages name file:line.
//! @throws LearnStateError for a state that does not parse or does not match the tables'
//! iteration.
[[nodiscard]] std::optional<LearnState> learn_state_of(const control::Tables& tables);

}  // namespace ilcan::ilc
