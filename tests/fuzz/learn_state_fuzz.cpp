// libFuzzer target: the learn state (a YAML file, or the one-line form in a tables header).
// Contract: a LearnStateError, or a state whose values are in range and which formats and
// parses back to itself, in both forms.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>

#include "fuzz_support.hpp"
#include "ilcan/ilc/learn_state.hpp"

namespace {

bool same(const ilcan::ilc::LearnState& a, const ilcan::ilc::LearnState& b) {
  if (a.setting != b.setting || a.iteration != b.iteration) return false;
  for (std::size_t i = 0; i < a.joints.size(); ++i) {
    const auto& x = a.joints[i];
    const auto& y = b.joints[i];
    if (x.gamma_u != y.gamma_u || x.gamma_r != y.gamma_r || x.ep_norm2 != y.ep_norm2 ||
        x.e0_inf != y.e0_inf || x.best_rms != y.best_rms || x.best_iteration != y.best_iteration)
      return false;
  }
  return true;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  ilcan::ilc::LearnState s;
  try {
    s = ilcan::ilc::parse_learn_state(text, "fuzz.yaml");
  } catch (const ilcan::ilc::LearnStateError&) {
    return 0;
  }
  for (const auto& j : s.joints)
    if (!(j.gamma_u > 0 && j.gamma_u <= 1 && j.gamma_r >= 0 && j.gamma_r <= 1 &&
          std::isfinite(j.ep_norm2) && j.ep_norm2 >= 0 && !std::isnan(j.best_rms)))
      ilcan::fuzz::broken("learn state", "a value out of range was accepted");
  if (!same(ilcan::ilc::parse_learn_state(ilcan::ilc::format_learn_state(s), "f"), s))
    ilcan::fuzz::broken("learn state", "format/parse is not the identity");
  if (!same(ilcan::ilc::parse_learn_state(ilcan::ilc::format_learn_state_line(s), "l"), s))
    ilcan::fuzz::broken("learn state", "the one-line form is not the identity");
  return 0;
}
