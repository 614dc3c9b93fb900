// libFuzzer target: the tables reader and the check against the default configuration (what
// ilcan-rt does with --tables before it enables a drive). Contract: a TablesError, or tables
// whose every number is finite and whose sizes match the header; and the same text parses to
// the same tables twice.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>

#include "fuzz_support.hpp"
#include "ilcan/config/robot_config.hpp"
#include "ilcan/control/tables.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  ilcan::control::Tables t;
  try {
    t = ilcan::control::parse_tables(text, "fuzz.csv");
  } catch (const ilcan::control::TablesError&) {
    return 0;
  }
  const std::size_t mn = t.header.samples * t.header.joints;
  if (t.time_s.size() != t.header.samples || t.reference_rad.size() != mn ||
      t.feedforward_Nm.size() != mn || t.r_q_rad.size() != mn || t.tau_nl_Nm.size() != mn)
    ilcan::fuzz::broken("tables", "column sizes differ from the header");
  for (const auto* col : {&t.time_s, &t.reference_rad, &t.feedforward_Nm, &t.r_q_rad, &t.tau_nl_Nm})
    for (double v : *col)
      if (!std::isfinite(v)) ilcan::fuzz::broken("tables", "a non-finite number was accepted");
  try {
    ilcan::control::check_tables(t, ilcan::fuzz::default_config());
  } catch (const ilcan::control::TablesError&) {
  }
  const ilcan::control::Tables again = ilcan::control::parse_tables(text, "fuzz.csv");
  if (again.reference_rad != t.reference_rad || again.header.learn_state != t.header.learn_state)
    ilcan::fuzz::broken("tables", "two parses of one text differ");
  return 0;
}
