// candump log files (`candump -l` / `-L` format, can-utils lib.c): reader and writer.
//
// Grammar of one line (facts.md; can-utils candump.c and lib.c are the specification):
//   (S+.FFFFFF[FFF]) <pad><iface> <frame>[ R| T]
//   DROPCOUNT: dropped N CAN frame[s] on '<iface>' socket (total drops M)
// S+: 1..20 decimal digits (candump: `%010lu`, `-t z` in newer can-utils: `%03lu`).
// <pad>: spaces, candump's `%*s` right-alignment of the name to the longest name so far.
// <frame>: III#data | IIIIIIII#data | id#R[len[_dlc]] | id#data_<dlc> | id##<flags>data
//          (error frames: 8 hex digits with 0x20000000 set; an 8-digit id without it is a
//          29-bit id). data: 0..8 bytes (classic) or a CAN FD length, as upper-case hex pairs.
// Lines that start with neither '(' nor "DROPCOUNT" are ignored and counted (canplayer skips
// them too); a missing newline at the end of the text is accepted.
//
// The reader accepts exactly what candump (2020.11 and newer) writes and nothing looser, so that
// writing what was read reproduces the input byte for byte: the seconds' digit count, the
// number of fractional digits, the name padding of every line, the FD flag nibble (FDF 0x4
// kept as read), the raw DLC and the direction suffix are kept. It rejects what cansend
// accepts but candump never writes: lower-case hex, `r`, `R0`, '.' separators, CAN XL frames.
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <functional>
#include <memory>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "ilcan/drivers/can_frame.hpp"

namespace ilcan::drivers {

//! Direction suffix of a log line (`candump -x`).
enum class LogDirection : std::uint8_t { kNone, kRx, kTx };

//! One entry of a log: a frame or a DROPCOUNT line.
struct LogEntry {
  enum class Kind : std::uint8_t { kFrame, kDropCount };
  std::uint64_t sec = 0;                   //!< timestamp, whole seconds
  std::uint32_t nsec = 0;                  //!< timestamp, nanoseconds 0..999'999'999
  std::uint8_t frac_digits = 6;            //!< 6 (µs) or 9 (ns) fractional digits
  std::uint8_t sec_digits = 10;            //!< seconds zero-padded to this many digits (1..20)
  LogDirection dir = LogDirection::kNone;  //!< ` R` / ` T` suffix
  //! Columns the padded name took on this line (candump's `%*s` width when it was written);
  //! 0: pad to the log's or writer's iface_width. Set by the reader on every frame line.
  std::uint8_t name_width = 0;
  std::uint16_t iface = 0;        //!< index into CandumpLog::interfaces
  Kind kind = Kind::kFrame;       //!< what the line was (here to pack: 104 bytes)
  CanFrame frame;                 //!< the frame (kFrame)
  std::uint32_t dropped = 0;      //!< frames dropped (kDropCount)
  std::uint32_t total_drops = 0;  //!< total drops so far (kDropCount)

  //! Timestamp in [ns] since the epoch (saturates beyond year 2262).
  //! A DROPCOUNT line has no timestamp of its own: the reader gives it the one of the next
  //! frame line (the reception that reported the drop), or of the previous one at the end.
  [[nodiscard]] std::int64_t t_ns() const noexcept;
  //! Sets sec and nsec from a time in [ns] since the epoch (negative clamps to 0).
  void set_t_ns(std::int64_t t_ns) noexcept;

  //! A frame entry at t_ns [ns], as the trace writer and the vcan tests build them.
  [[nodiscard]] static LogEntry frame_entry(const CanFrame& f, std::int64_t t_ns,
                                            std::uint16_t iface = 0,
                                            LogDirection dir = LogDirection::kNone,
                                            std::uint8_t frac_digits = 6) noexcept;
  //! A DROPCOUNT entry: `dropped` frames lost, `total_drops` so far on that socket.
  [[nodiscard]] static LogEntry drop_entry(std::uint32_t dropped, std::uint32_t total_drops,
                                           std::uint16_t iface = 0) noexcept;

  //! Every field equal (frames compared as CanFrame::operator== does).
  friend bool operator==(const LogEntry&, const LogEntry&) = default;
};

//! Frame lines whose timestamp (LogEntry::t_ns) is before the previous frame line's, on any
//! interface: a capture stamps every line from one clock, so a step back is a clock step, a
//! merge or an edit, and intervals across it mean nothing. Kept by every reader.
struct TimeSteps {
  std::size_t back = 0;          //!< frame lines that go back in time
  std::size_t first_line = 0;    //!< line number (1-based) of the first of them; 0: none
  std::int64_t first_ns = 0;     //!< its timestamp [ns]
  std::int64_t previous_ns = 0;  //!< the timestamp of the frame line before it [ns]

  //! Notes the timestamp t_ns of a frame on line `line` after one at `previous_ns`.
  void step(std::int64_t t_ns, std::int64_t previous, std::size_t line) noexcept {
    if (t_ns >= previous) [[likely]]
      return;
    if (back++ == 0) {
      first_line = line;
      first_ns = t_ns;
      previous_ns = previous;
    }
  }
};

//! A parsed log: its entries and the interface names they refer to.
struct CandumpLog {
  std::vector<std::string> interfaces;  //!< interface names, in order of first appearance
  std::vector<LogEntry> entries;        //!< every frame and DROPCOUNT line, in file order
  std::size_t iface_width = 0;          //!< widest padded name field of the file (max name_width)
  std::size_t bad_lines = 0;            //!< malformed lines skipped (ReadOptions::skip_bad)
  std::size_t ignored_lines = 0;        //!< lines starting with neither '(' nor DROPCOUNT
  std::vector<std::string> bad_line_messages;  //!< first few skipped-line messages
  TimeSteps time_steps;                        //!< frame lines whose timestamp goes back

  //! Name of the interface an entry refers to. @throws std::out_of_range on a bad index.
  [[nodiscard]] const std::string& iface_name(const LogEntry& e) const {
    return interfaces.at(e.iface);
  }
};

//! A malformed line, with where and what was expected.
//! what(): "file:line: expected <what> but found '<excerpt>'".
class CandumpError : public std::runtime_error {
 public:
  //! what_expected: the text after "file:line: ", e.g. "expected ')' ... but found 'x'".
  CandumpError(std::string file, std::size_t line, const std::string& what_expected);
  [[nodiscard]] const std::string& file() const noexcept { return file_; }
  [[nodiscard]] std::size_t line() const noexcept { return line_; }

 private:
  std::string file_;
  std::size_t line_;
};

//! How to read.
struct ReadOptions {
  bool skip_bad = false;             //!< count and skip malformed lines instead of throwing
  std::size_t max_bad_messages = 8;  //!< how many skipped-line messages to keep
};

//! Parses a whole log held in memory. `name` is used in messages.
//! @throws CandumpError on the first malformed line unless opts.skip_bad.
[[nodiscard]] CandumpLog parse_candump(std::string_view text, std::string_view name = "<memory>",
                                       ReadOptions opts = {});

//! Reads a log file, a FIFO or a pipe (`candump -L can0 | ...` via /dev/stdin) in 256 KiB
//! chunks; the file name is used in messages. (Not memory-mapped: mapping page-cache pages
//! measured slower than read() into a reused buffer.)
//! @throws std::runtime_error naming the path and errno when it cannot be read, CandumpError
//! on a malformed line unless opts.skip_bad.
[[nodiscard]] CandumpLog read_candump_file(const std::string& path, ReadOptions opts = {});

//! Receives a streamed log batch by batch: log.entries holds this batch only (in file order;
//! every entry comes once, DROPCOUNT entries with their timestamp), log.interfaces every name
//! so far (indices stay valid), the counts (bad_lines, ignored_lines, iface_width) so far.
using EntrySink = std::function<void(const CandumpLog& log)>;

//! Reads a log like read_candump_file but hands its entries to on_batch in batches of about
//! 256 KiB of text instead of keeping them: memory stays at one batch (≈ 0.5 MB) and the
//! interface names, whatever the size of the file. Returns the log without entries (names,
//! widest name field, counts). @throws as read_candump_file, and what on_batch throws.
CandumpLog stream_candump_file(const std::string& path, const EntrySink& on_batch,
                               ReadOptions opts = {});

//! Parses the frame part alone (`123#DEADBEEF`, exactly as candump writes it) into out.
//! Returns false (out unspecified) when text is not one valid frame. Noexcept, no allocation.
[[nodiscard]] bool parse_frame(std::string_view text, CanFrame& out) noexcept;

//! Longest interface name, and widest padded name field, the reader and writer handle.
inline constexpr std::size_t kMaxIfaceName = 64;

//! Longest text format_entry writes for one line (with the newline), for any name and width
//! up to kMaxIfaceName.
inline constexpr std::size_t kMaxLogLine = 256;

//! Writes one line (with '\n') into out (>= kMaxLogLine bytes): the name right-aligned to
//! iface_width columns (`%*s`), the timestamp with e.sec_digits and e.frac_digits digits.
//! Returns its length, or 0 (nothing written) when the name or the width exceeds
//! kMaxIfaceName. Noexcept and allocation-free, so the real-time trace writer can use it.
std::size_t format_entry(const LogEntry& e, std::string_view iface_name, std::size_t iface_width,
                         char* out) noexcept;

//! Formats the frame part alone (`123#DEADBEEF`) into out (>= 140 bytes); returns its length.
//! Like can-utils: classic data is cut at 8 bytes, FD at 64; error frames are written as
//! classic data frames with 0x20000000 in the id.
std::size_t format_frame(const CanFrame& f, char* out) noexcept;

//! Re-emits a whole log exactly (canonical candump text). Each line is padded to its entry's
//! name_width, or to log.iface_width when that is 0.
//! @throws std::out_of_range when an entry's iface is not an index into log.interfaces,
//! std::invalid_argument when a name or width exceeds kMaxIfaceName.
[[nodiscard]] std::string format_candump(const CandumpLog& log);

//! Writes log lines to a file through a large buffer (non-real-time side).
class CandumpWriter {
 public:
  //! Opens path for writing (truncates); names are padded to iface_width unless an entry
  //! carries its own name_width. @throws std::runtime_error naming the path and errno.
  explicit CandumpWriter(const std::string& path, std::size_t iface_width = 0);
  ~CandumpWriter();
  CandumpWriter(const CandumpWriter&) = delete;
  CandumpWriter& operator=(const CandumpWriter&) = delete;

  //! Appends one entry. @throws std::runtime_error on a write error or after close(),
  //! std::invalid_argument when the name or width exceeds kMaxIfaceName.
  void write(const LogEntry& e, std::string_view iface_name);
  //! Flushes and closes; @throws std::runtime_error on a write error. Called by the destructor
  //! (which swallows the error: call close() to see it).
  void close();

 private:
  std::FILE* file_ = nullptr;
  std::string path_;
  std::size_t iface_width_;
  std::unique_ptr<char[]> buffer_;  //!< stdio buffer (1 MiB)
};

}  // namespace ilcan::drivers
