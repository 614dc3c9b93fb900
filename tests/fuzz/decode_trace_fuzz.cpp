// libFuzzer target: decode_trace, the offline decoder of a run's candump trace onto the SYNC
// grid (what `ilcan estimate` and `ilcan learn` read), on arbitrary logs for the default
// configuration. Contract: a TraceError (or std::invalid_argument for an impossible request),
// or samples whose every series has one value per sample.
#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>

#include "fuzz_support.hpp"
#include "ilcan/config/robot_config.hpp"
#include "ilcan/drivers/candump_log.hpp"
#include "ilcan/estimation/trace_samples.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  ilcan::fuzz::Input in(data, size);
  ilcan::estimation::TraceOptions opts;
  const std::uint8_t o = in.u8();
  opts.drop_partial_last_cycle = (o & 1) != 0;
  ilcan::drivers::ReadOptions ro;
  ro.skip_bad = true;
  const ilcan::drivers::CandumpLog log =
      ilcan::drivers::parse_candump(in.rest(), "fuzz.log", ro);
  try {
    const ilcan::estimation::TraceSamples s = ilcan::estimation::decode_trace(ilcan::fuzz::default_config(), log, opts);
    (void)s;
  } catch (const ilcan::estimation::TraceError&) {
  } catch (const std::invalid_argument&) {
  }
  return 0;
}
