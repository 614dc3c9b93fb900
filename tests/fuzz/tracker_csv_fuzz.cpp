// libFuzzer target: the ground-truth tracker CSV reader (`ilcan estimate --tracker`, scoring).
// Contract: a std::runtime_error naming the file, or samples that are finite, within 100 m and
// strictly increasing in time.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>

#include "fuzz_support.hpp"
#include "ilcan/sim/sensors.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  std::vector<ilcan::sim::TrackerSample> s;
  try {
    s = ilcan::sim::parse_tracker_csv(text, "fuzz.csv");
  } catch (const std::runtime_error& e) {
    if (std::string(e.what()).find("fuzz.csv") == std::string::npos)
      ilcan::fuzz::broken("tracker CSV", std::string("an error naming no file: ") + e.what());
    return 0;
  }
  for (std::size_t i = 0; i < s.size(); ++i) {
    if (!std::isfinite(s[i].t_s) || s[i].t_s < 0 || !s[i].p_WE.allFinite() ||
        s[i].p_WE.cwiseAbs().maxCoeff() > 100.0)
      ilcan::fuzz::broken("tracker CSV", "a sample out of range was accepted");
    if (i > 0 && !(s[i].t_s > s[i - 1].t_s))
      ilcan::fuzz::broken("tracker CSV", "times that do not increase were accepted");
  }
  return 0;
}
