// The tables file: what the offline tool hands the real-time controller for one iteration k,
// and what the controller plays (table_player.hpp). Configure time only: everything here may
// allocate and throw.
//
// Format, version 1 — a CSV file with a `#` comment header, UTF-8, '\n' line ends (a '\r'
// before the '\n' is accepted when reading):
//
//   # ilcan tables
//   # format_version: 1
//   # robot: fanuc-m16ib20
//   # trajectory: square
//   # sample_period_s: 0.001
//   # joints: 6
//   # iteration: 0
//   # samples: 10001
//   # learn_state: {format_version: 1, setting: "RefILC(L)+TrqILC(L)", iteration: 1, …}
//   t_s,qref_rad_1,…,qref_rad_6,tauff_Nm_1,…,tauff_Nm_6,rq_rad_1,…,rq_rad_6,taunl_Nm_1,…,taunl_Nm_6
//   0,0.5,…
//   0.001,0.5001,…
//
// - Line 1 is exactly `# ilcan tables`. Then header lines `# key: value`, each of the seven keys
//   above exactly once and `learn_state` at most once, in any order; an unknown key is an error. Lines starting with `##` are
//   free comments and are ignored anywhere before the column line.
//     format_version   1
//     robot            robot name; must equal the configuration's `robot`
//     trajectory       trajectory name (informative)
//     sample_period_s  sample period T [s]; must equal the configuration's control period
//     joints           joint count n (1…64); must equal the configuration's joint count
//     iteration        ILC iteration k (0 = initial run)
//     samples          sample count M (≥ 1); must equal the number of data lines
//     learn_state      optional: the learning's state after the step that wrote these tables,
//                      one line of text that ilc/learn_state.hpp writes and reads (flow YAML);
//                      kept here, not in a file beside, so that tables and state are written
//                      by one rename: no crash can leave new tables beside an old state. The
//                      controller ignores it.
// - The column line names the 1 + 4n columns exactly as above (joint numbers are 1-based, in
//   configuration order):
//     t_s         sample time t_j [s] = j·T (checked to 1e-6·T), starting at 0
//     qref_rad_i  q̄_md(j) = q_md(j) + r_q(j), motor-side reference of joint i [rad] (eq. 8)
//     tauff_Nm_i  τ_ff(j) = F2 q̄_md(j) + τ_nl(j), motor-side feedforward torque [Nm] (eq. 8, 10)
//     rq_rad_i    learned reference update r_q(j), motor side [rad]
//     taunl_Nm_i  learned torque update τ_nl(j), motor side [Nm]
//   Only qref and tauff are played; rq and taunl record how they were made (the next
//   iteration's learning starts from them).
// - Then exactly M data lines of 1 + 4n comma-separated decimal numbers (spaces around a number
//   are allowed; NaN and Inf are not). The writer prints the shortest text that reads back to
//   the same double, so a round trip is exact. No blank line inside the data; blank lines at
//   the end of the file are ignored.
// Against a robot configuration, every qref must lie within the joint's load-side position
// limits times its gear ratio (motor side) and every |tauff| within its torque limit; every
// |rq| within the width of that motor-side range and every |taunl| within twice the torque
// limit (sanity bounds: the next learn step starts from them).
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "ilcan/config/robot_config.hpp"
#include "ilcan/control/table_player.hpp"

namespace ilcan::control {

inline constexpr int kTablesFormatVersion = 1;       //!< the version this code reads and writes
inline constexpr std::size_t kTablesMaxJoints = 64;  //!< sanity bound on the joint count

//! The header of a tables file.
struct TablesHeader {
  int format_version = kTablesFormatVersion;  //!< file format version
  std::string robot;                          //!< robot name (the configuration's `robot`)
  std::string trajectory;                     //!< trajectory name
  double sample_period_s = 0;                 //!< sample period T [s]
  std::size_t joints = 0;                     //!< joint count n
  std::uint32_t iteration = 0;                //!< ILC iteration k
  std::size_t samples = 0;                    //!< sample count M
  std::string learn_state;  //!< optional one-line learn state ("" = none; see above)
};

//! Where a tables object came from, so later checks can name file:line.
struct TablesOrigin {
  std::string source;       //!< file path, or "" for tables made in memory
  int robot_line = 0;       //!< line of the `robot` key (1-based; 0 = unknown)
  int period_line = 0;      //!< line of the `sample_period_s` key
  int joints_line = 0;      //!< line of the `joints` key
  int learn_state_line = 0;  //!< line of the `learn_state` key (0 = none)
  int first_data_line = 0;  //!< line of sample 0; sample j is on first_data_line + j
};

//! Tables of one iteration: columns on one sample grid, each joint-valued column sample-major
//! (value of joint i at sample j at index j·n + i), sized samples × joints.
struct Tables {
  TablesHeader header;                 //!< header
  std::vector<double> time_s;          //!< t_j [s], M values
  std::vector<double> reference_rad;   //!< q̄_md, motor-side reference [rad], M·n values
  std::vector<double> feedforward_Nm;  //!< τ_ff, motor-side feedforward torque [Nm], M·n
  std::vector<double> r_q_rad;         //!< learned reference update r_q, motor side [rad], M·n
  std::vector<double> tau_nl_Nm;       //!< learned torque update τ_nl, motor side [Nm], M·n
  TablesOrigin origin;                 //!< where it came from (messages only)

  //! Zero tables for this header: time_s = j·T, every other column 0.
  //! @throws TablesError when the header is not one this format can carry.
  [[nodiscard]] static Tables zeros(const TablesHeader& header);

  //! What the player plays: the reference and feedforward columns, viewed, not copied.
  [[nodiscard]] TablesView view() const noexcept;

  //! Index of joint i at sample j in the joint-valued columns.
  [[nodiscard]] std::size_t at(std::size_t j, std::size_t i) const noexcept {
    return j * header.joints + i;
  }
};

//! Everything wrong with a tables file or object, one problem per line of what() (at most
//! kTablesMaxProblems listed, then a count of the rest).
class TablesError : public std::runtime_error {
 public:
  explicit TablesError(std::vector<std::string> problems);
  [[nodiscard]] const std::vector<std::string>& problems() const noexcept { return problems_; }

 private:
  std::vector<std::string> problems_;
};

inline constexpr std::size_t kTablesMaxProblems = 20;  //!< problems listed in what()

//! Reads and checks a tables file on its own: header, column line, every number finite, the
//! sample count, the time grid. @throws TablesError with file:line, what was expected and what
//! was found, for every problem (or when the file cannot be read).
[[nodiscard]] Tables read_tables(const std::string& path);

//! Parses tables text; `source` names it in messages. @throws TablesError as read_tables.
[[nodiscard]] Tables parse_tables(std::string_view text, const std::string& source);

//! Checks tables against a robot configuration: robot name, joint count and sample period of
//! the header; the columns' sizes, finiteness and time grid; every reference within the joint's
//! load-side position limits × gear ratio and every feedforward within its torque limit.
//! @throws TablesError naming file:line (from tables.origin), sample, joint and column.
void check_tables(const Tables& tables, const config::RobotConfig& cfg);

//! read_tables(path), then check_tables(…, cfg). @throws TablesError.
[[nodiscard]] Tables load_tables(const std::string& path, const config::RobotConfig& cfg);

//! Test seam of the writer: called after each data row has been handed to the kernel (write(2)
//! on the temporary file), with a path that opens the temporary (io::AtomicFile::temp_path:
//! "/proc/self/fd/N" while it is unnamed) and the rows written so far. It may throw (the writer
//! then removes the temporary and rethrows) or kill the process.
using TablesWriteHook = std::function<void(const std::string& temp_path, std::size_t rows)>;

//! Writes tables atomically with io::AtomicFile: an unnamed temporary next to `path`, fsync,
//! named and renamed over `path`, fsync of the directory. An interrupted or failed write leaves
//! an existing `path` untouched, and a killed writer leaves no temporary behind (where the file
//! system has O_TMPFILE). The new file keeps the permissions of the file it replaces (else
//! 0666 & ~umask). A symlink at `path` is replaced, not followed.
//! @throws TablesError when the tables are inconsistent (nothing is written then);
//! std::system_error when a system call fails (the path, the step and strerror).
void write_tables(const std::string& path, const Tables& tables, const TablesWriteHook& hook = {});

//! The column line of a file for n joints (without line end).
[[nodiscard]] std::string tables_column_line(std::size_t joints);

}  // namespace ilcan::control
