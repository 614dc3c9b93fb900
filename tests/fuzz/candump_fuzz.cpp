// libFuzzer target for the candump log reader. Beyond "no crash, no UB, no leak" it checks the
// reader's contract on every input:
//  - strict parse: it throws CandumpError, or format_candump() reproduces the input exactly
//    (less ignored lines, plus a final newline), and that output parses to the same entries;
//  - skip_bad parse: never throws; what it kept re-emits and re-parses to the same entries;
//  - parse_frame on the first line: accepted text is re-emitted by format_frame exactly.
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <string_view>

#include "ilcan/drivers/candump_log.hpp"

namespace {

using ilcan::drivers::CandumpError;
using ilcan::drivers::CandumpLog;

// The lines the reader keeps ('(' or "DROPCOUNT" first), each with its '\n'.
std::string kept_lines(std::string_view text) {
  std::string out;
  while (!text.empty()) {
    const std::size_t nl = text.find('\n');
    const std::string_view line = text.substr(0, nl);
    if (!line.empty() && (line[0] == '(' || line.substr(0, 9) == "DROPCOUNT")) {
      out.append(line);
      out += '\n';
    }
    if (nl == std::string_view::npos) break;
    text.remove_prefix(nl + 1);
  }
  return out;
}

[[noreturn]] void broken(const char* what, std::string_view a, std::string_view b) {
  std::fprintf(
      stderr,
      "candump contract broken: %s\n--- expected (%zu bytes)\n%.*s\n--- got (%zu bytes)\n%.*s\n",
      what, a.size(), static_cast<int>(a.size()), a.data(), b.size(), static_cast<int>(b.size()),
      b.data());
  std::abort();
}

bool same(const CandumpLog& a, const CandumpLog& b) {
  return a.entries == b.entries && a.interfaces == b.interfaces && a.iface_width == b.iface_width;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);

  try {
    const CandumpLog log = ilcan::drivers::parse_candump(text, "fuzz");
    const std::string out = ilcan::drivers::format_candump(log);
    const std::string want = kept_lines(text);
    if (out != want) broken("strict parse -> format is not the input", want, out);
    const CandumpLog again = ilcan::drivers::parse_candump(out, "again");
    if (!same(again, log)) broken("re-parse differs", want, out);
  } catch (const CandumpError& e) {
    if (e.line() == 0) broken("error without a line", text, e.what());
  }

  ilcan::drivers::ReadOptions opts;
  opts.skip_bad = true;
  const CandumpLog log = ilcan::drivers::parse_candump(text, "fuzz", opts);
  if (log.bad_line_messages.size() > opts.max_bad_messages) broken("too many messages", "", "");
  const std::string out = ilcan::drivers::format_candump(log);
  const CandumpLog again = ilcan::drivers::parse_candump(out, "again");
  if (!same(again, log) || again.bad_lines != 0 || again.ignored_lines != 0)
    broken("skip_bad output does not re-parse to itself", text, out);

  const std::string_view first = text.substr(0, text.find('\n'));
  ilcan::drivers::CanFrame f;
  if (ilcan::drivers::parse_frame(first, f)) {
    char buf[160];
    const std::string_view back(buf, ilcan::drivers::format_frame(f, buf));
    if (back != first) broken("parse_frame -> format_frame is not the input", first, back);
  }
  return 0;
}
