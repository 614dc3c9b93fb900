// The subcommands of the `ilcan` tool. Each registers itself on the CLI11 app.
#pragma once

#include <string>
#include <vector>

#include <CLI/CLI.hpp>

namespace ilcan::app {

void add_trace_commands(CLI::App& app);    // ilcan trace stats|cat
void add_busload_command(CLI::App& app);   // ilcan busload
void add_trace_decode_command(CLI::App& trace);  // ilcan trace decode
void add_trace_report_command(CLI::App& trace);  // ilcan trace report
void add_sim_command(CLI::App& app);       // ilcan sim (when built with ilcan::sim)
void add_study_commands(CLI::App& app);    // ilcan tables init | estimate | learn | experiment
void add_identify_command(CLI::App& app);  // ilcan identify
void add_eds_command(CLI::App& app);       // ilcan eds check

//! Thrown by a subcommand for a user error: printed as "ilcan: <message>", exit code 1.
struct UserError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

//! `--realism-off A,B` and `--realism-only C,D` (at most one of them; sim/realism.hpp) of a
//! command into the list of effects switched off. Registers both options on cmd.
struct RealismEffectFlags {
  std::vector<std::string> off, only;
  void add_to(CLI::App* cmd);
  //! @throws UserError for both given, or an unknown name (listing the valid ones).
  [[nodiscard]] std::vector<std::string> effects_off(const char* command) const;
};

}  // namespace ilcan::app
