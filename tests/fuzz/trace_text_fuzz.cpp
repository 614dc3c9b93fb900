// libFuzzer target for the Vector ASC, PEAK TRC and BLF readers (issue 20). The first byte picks
// the reader (% 3: ASC, TRC, BLF), the rest is the file. Beyond "no crash, no UB, no leak":
//  - strict parse throws CandumpError with a line (BLF: object) number, or succeeds with no bad
//  lines;
//  - skip_bad parse throws only on binary data (NUL or control bytes; BLF: a broken chain of
//  objects, which no skipping can get past), and equals the strict result when that succeeded;
//  - what was read is valid candump: format_candump re-parses to the same entries.
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <optional>
#include <string>
#include <string_view>

#include "ilcan/drivers/trace_formats.hpp"

namespace {

using ilcan::drivers::CandumpError;
using ilcan::drivers::CandumpLog;
using ilcan::drivers::ReadOptions;

[[noreturn]] void broken(const char* what, std::string_view detail) {
  std::fprintf(stderr, "ASC/TRC reader contract broken: %s\n%.*s\n", what,
               static_cast<int>(detail.size()), detail.data());
  std::abort();
}

// Same frames, times, interfaces and directions (the re-read sets each line's name width).
bool same_frames(const CandumpLog& a, const CandumpLog& b) {
  if (a.entries.size() != b.entries.size() || a.interfaces != b.interfaces) return false;
  for (std::size_t i = 0; i < a.entries.size(); ++i) {
    const auto& x = a.entries[i];
    const auto& y = b.entries[i];
    if (x.t_ns() != y.t_ns() || !(x.frame == y.frame) || x.iface != y.iface || x.dir != y.dir)
      return false;
  }
  return true;
}

enum class Format { kAsc, kTrc, kBlf };

CandumpLog parse(Format f, std::string_view text, ReadOptions o) {
  switch (f) {
    case Format::kTrc:
      return ilcan::drivers::parse_trc(text, "fuzz", o);
    case Format::kBlf:
      return ilcan::drivers::parse_blf(text, "fuzz", o);
    case Format::kAsc:
      break;
  }
  return ilcan::drivers::parse_asc(text, "fuzz", o);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  const Format format = static_cast<Format>(data[0] % 3U);
  const std::string_view text(reinterpret_cast<const char*>(data) + 1, size - 1);
  std::optional<CandumpLog> strict;
  try {
    strict = parse(format, text, {});
    if (strict->bad_lines != 0) broken("strict parse counted bad lines", text);
  } catch (const CandumpError& e) {
    if (e.line() == 0 && format != Format::kBlf) broken("error without a line", e.what());
  }
  ReadOptions o;
  o.skip_bad = true;
  CandumpLog log;
  try {
    log = parse(format, text, o);
  } catch (const CandumpError& e) {  // binary data is refused even with skip_bad, nothing else
    if (format != Format::kBlf && std::string_view(e.what()).find("binary data") == std::string_view::npos)
      broken("skip_bad parse threw", e.what());
    if (strict) broken("skip_bad refused what a strict parse read", e.what());
    return 0;
  }
  if (log.bad_line_messages.size() > o.max_bad_messages) broken("too many messages", text);
  if (strict && (strict->entries != log.entries || strict->interfaces != log.interfaces))
    broken("skip_bad differs from a strict parse that succeeded", text);
  const std::string out = ilcan::drivers::format_candump(log);
  const CandumpLog again = ilcan::drivers::parse_candump(out, "again");
  if (!same_frames(again, log) || again.bad_lines != 0)
    broken("what was read is not valid candump", out);
  return 0;
}
