// ilcan trace stats|cat FILE — look into a trace (candump log, Vector ASC or PEAK TRC).
#include <algorithm>
#include <cstdio>
#include <cstring>
#include <cerrno>
#include <optional>
#include <string>

#include "commands.hpp"
#include "trace_time_steps.hpp"
#include "ilcan/io/atomic_file.hpp"
#include "ilcan/drivers/candump_log.hpp"
#include "ilcan/drivers/error_frame.hpp"
#include "ilcan/drivers/trace_formats.hpp"
#include "ilcan/drivers/trace_stats.hpp"

namespace ilcan::app {
namespace {

struct TraceOptions {
  std::string file;
  bool skip_bad = false;
  std::uint32_t bitrate = 1'000'000;
  std::uint32_t fd_data_bitrate = 0;
  double gap_factor = 1.5;
  std::size_t max_ids = 40;
  std::string out;
};

//! Streams the trace (the entries are never all in memory) into on_batch; then reports the
//! malformed lines skipped. Returns the log without entries (names, counts).
drivers::CandumpLog stream_log(const TraceOptions& o, const drivers::EntrySink& on_batch) {
  drivers::ReadOptions ro;
  ro.skip_bad = o.skip_bad;
  drivers::CandumpLog log = drivers::stream_trace_file(o.file, on_batch, ro);
  if (log.bad_lines > 0) {
    std::fprintf(stderr, "ilcan: %s: skipped %zu malformed line(s)\n", o.file.c_str(),
                 log.bad_lines);
    for (const auto& m : log.bad_line_messages) std::fprintf(stderr, "  %s\n", m.c_str());
  }
  return log;
}

void print_stats(const TraceOptions& o) {
  drivers::TraceStatsOptions so;
  so.timing = {o.bitrate, o.fd_data_bitrate};
  so.gap_factor = o.gap_factor;
  drivers::TraceStatsBuilder builder(so);
  const drivers::CandumpLog log =
      stream_log(o, [&](const drivers::CandumpLog& batch) { builder.add(batch); });
  const drivers::TraceStats s = builder.finish();
  std::printf("%s: %llu frames, %zu interface(s), %.6f s", o.file.c_str(),
              static_cast<unsigned long long>(s.frames), s.interfaces.size(), s.duration_s);
  if (s.duration_s > 0) std::printf(", %.1f frames/s", static_cast<double>(s.frames) / s.duration_s);
  std::printf("\n");
  std::fputs(time_steps_warning(o.file, log.time_steps).c_str(), stdout);
  std::printf("\n%-10s %9s %7s %7s %8s %8s %9s  (load at %u bit/s%s)\n", "interface", "frames",
              "FD", "errors", "bus-off", "dropped", "load", o.bitrate,
              o.fd_data_bitrate ? (", FD data " + std::to_string(o.fd_data_bitrate)).c_str() : "");
  for (const auto& i : s.interfaces) {
    std::printf("%-10s %9llu %7llu %7llu %8llu %8llu %8.1f%%\n", i.name.c_str(),
                static_cast<unsigned long long>(i.frames),
                static_cast<unsigned long long>(i.fd_frames),
                static_cast<unsigned long long>(i.error_frames),
                static_cast<unsigned long long>(i.bus_off),
                static_cast<unsigned long long>(i.dropped), 100.0 * i.load);
    if (i.error_frames > 0)
      std::printf("%-10s max error counters: tx %u, rx %u; error-passive reports %llu\n", "",
                  i.max_tx_errors, i.max_rx_errors,
                  static_cast<unsigned long long>(i.error_passive));
  }
  std::printf("\n%-10s %-10s %9s %11s %11s %11s %6s\n", "interface", "id", "frames", "rate [Hz]",
              "median [ms]", "max gap[ms]", "gaps");
  std::size_t shown = 0;
  std::uint64_t total_gaps = 0;
  for (const auto& id : s.ids) total_gaps += id.gaps;
  for (const auto& id : s.ids) {
    if (shown++ == o.max_ids) {
      std::printf("... %zu more id(s); use --max-ids\n", s.ids.size() - o.max_ids);
      break;
    }
    char idtext[16];
    std::snprintf(idtext, sizeof idtext, id.extended ? "%08X" : "%03X", id.id);
    const double span = id.last_s - id.first_s;
    const double rate = span > 0 ? static_cast<double>(id.count - 1) / span : 0.0;
    std::printf("%-10s %-10s %9llu %11.1f %11.3f %11.3f %6llu\n",
                log.interfaces[id.iface].c_str(), (std::string(idtext) + (id.fd ? " FD" : "")).c_str(),
                static_cast<unsigned long long>(id.count), rate, id.median_period_s * 1e3,
                id.max_interval_s * 1e3, static_cast<unsigned long long>(id.gaps));
  }
  std::printf("\ngaps (interval > %.2f x median): %llu%s\n", o.gap_factor,
              static_cast<unsigned long long>(total_gaps), total_gaps ? "" : " — none");
  std::printf("DROPCOUNT lines: %llu\n", static_cast<unsigned long long>(s.drop_lines));
}

void cat_log(const TraceOptions& o) {
  // -o equal to the input would truncate what is being read: refused before anything is read.
  try {
    io::refuse_output_over_input("-o", o.out, {{"the input", o.file}});
  } catch (const std::invalid_argument& e) {
    throw UserError(e.what());
  }
  // Streamed, batch by batch: to standard output as it is read (a malformed line stops it
  // there, with an error), or into -o atomically (killed mid-write or on a full disk, or on a
  // malformed line, the old file at -o is still whole).
  std::optional<io::AtomicFile> file;
  if (!o.out.empty()) file.emplace(o.out);
  (void)stream_log(o, [&](const drivers::CandumpLog& batch) {
    const std::string text = drivers::format_candump(batch);
    if (file) {
      file->write(text);
      return;
    }
    errno = 0;
    if (std::fwrite(text.data(), 1, text.size(), stdout) != text.size())
      throw UserError(std::string("writing the log to standard output failed: ") +
                      (errno != 0 ? std::strerror(errno) : "disk full or pipe closed?"));
  });
  if (file) {
    file->commit();
    return;
  }
  errno = 0;
  if (std::fflush(stdout) != 0)
    throw UserError(std::string("writing the log to standard output failed: ") +
                    (errno != 0 ? std::strerror(errno) : "disk full or pipe closed?"));
}

}  // namespace

void add_trace_commands(CLI::App& app) {
  static TraceOptions o;
  auto* trace = app.add_subcommand(
      "trace",
      "Read CAN traces: candump -l logs, Vector ASC (.asc), PEAK TRC 1.x/2.x (.trc) and Vector BLF "
      "(.blf), by name "
      "or by their first bytes.");
  trace->require_subcommand(1);

  auto* stats = trace->add_subcommand(
      "stats",
      "Frames per interface and id, rates, duration, gaps, estimated bus load (worst-case bit "
      "stuffing at the given bit rates), error frames and dropped frames of a trace.");
  stats->add_option("file", o.file, "trace file (candump log, .asc, .trc or .blf)")->required()->check(CLI::ExistingFile);
  stats->add_option("--bitrate", o.bitrate, "nominal bit rate for the load estimate [bit/s]")
      ->capture_default_str();
  stats->add_option("--fd-data-bitrate", o.fd_data_bitrate,
                    "CAN FD data bit rate for the load estimate [bit/s] (0: classic)")
      ->capture_default_str();
  stats->add_option("--gap-factor", o.gap_factor,
                    "an interval longer than this many median periods of the same id is a gap")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  stats->add_option("--max-ids", o.max_ids, "list at most this many ids")->capture_default_str();
  stats->add_flag("--skip-bad", o.skip_bad, "skip and count malformed lines instead of failing");
  stats->callback([] { print_stats(o); });

  auto* cat = trace->add_subcommand(
      "cat",
      "Re-emit a trace in canonical candump text (what candump -l itself writes); a valid "
      "candump log comes out byte for byte as it went in, an ASC, TRC or BLF file as a candump log "
      "(channel n as can<n-1>, Rx/Tx as R/T). With --skip-bad, malformed lines are dropped.");
  cat->add_option("file", o.file, "trace file (candump log, .asc, .trc or .blf)")->required()->check(CLI::ExistingFile);
  cat->add_option("-o,--output", o.out, "write here instead of standard output");
  cat->add_flag("--skip-bad", o.skip_bad, "skip and count malformed lines instead of failing");
  cat->callback([] { cat_log(o); });

  add_trace_decode_command(*trace);
  add_trace_report_command(*trace);
}

}  // namespace ilcan::app
