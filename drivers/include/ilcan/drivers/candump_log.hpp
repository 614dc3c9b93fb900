// candump log files (`candump -l` / `-L` format, can-utils lib.c): reader and writer.
//
// Grammar of one line (facts.md):
//   (SSSSSSSSSS.FFFFFF[FFF]) <pad><iface> <frame>[ R| T]
//   DROPCOUNT: dropped N CAN frame[s] on '<iface>' socket (total drops M)
// <frame>: III#data | IIIIIIII#data | III#R[len[_dlc]] | III#data_<dlc> | III##<flags>data
//          (error frames: 8 hex digits with 0x20000000 set).
// Writing what was read reproduces the input byte for byte: the number of fractional digits,
// the interface padding, the FD flag nibble and the direction suffix are kept.
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstdio>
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
  Kind kind = Kind::kFrame;                 //!< what the line was
  std::uint64_t sec = 0;                    //!< timestamp, whole seconds
  std::uint32_t nsec = 0;                   //!< timestamp, nanoseconds 0..999'999'999
  std::uint8_t frac_digits = 6;             //!< 6 (µs) or 9 (ns) fractional digits
  LogDirection dir = LogDirection::kNone;   //!< ` R` / ` T` suffix
  std::uint16_t iface = 0;                  //!< index into CandumpLog::interfaces
  CanFrame frame;                           //!< the frame (kFrame)
  std::uint32_t dropped = 0;                //!< frames dropped (kDropCount)
  std::uint32_t total_drops = 0;            //!< total drops so far (kDropCount)

  //! Timestamp in [ns] since the epoch (saturates beyond year 2262).
  [[nodiscard]] std::int64_t t_ns() const noexcept;
};

//! A parsed log: its entries and the interface names they refer to.
struct CandumpLog {
  std::vector<std::string> interfaces;  //!< interface names, in order of first appearance
  std::vector<LogEntry> entries;        //!< every frame and DROPCOUNT line, in file order
  std::size_t iface_width = 0;          //!< width candump padded names to (max name length)
  std::size_t bad_lines = 0;            //!< malformed lines skipped (ReadOptions::skip_bad)
  std::size_t ignored_lines = 0;        //!< blank or comment lines (not starting with '(')
  std::vector<std::string> bad_line_messages;  //!< first few skipped-line messages
};

//! A malformed line, with where and what was expected.
class CandumpError : public std::runtime_error {
 public:
  CandumpError(std::string file, std::size_t line, const std::string& what_expected);
  [[nodiscard]] const std::string& file() const noexcept { return file_; }
  [[nodiscard]] std::size_t line() const noexcept { return line_; }

 private:
  std::string file_;
  std::size_t line_;
};

//! How to read.
struct ReadOptions {
  bool skip_bad = false;  //!< count and skip malformed lines instead of throwing
};

//! Parses a whole log held in memory. `name` is used in messages.
//! @throws CandumpError on the first malformed line unless opts.skip_bad.
[[nodiscard]] CandumpLog parse_candump(std::string_view text, std::string_view name = "<memory>",
                                       ReadOptions opts = {});

//! Reads a log file (memory-mapped). @throws std::runtime_error when it cannot be read,
//! CandumpError on a malformed line unless opts.skip_bad.
[[nodiscard]] CandumpLog read_candump_file(const std::string& path, ReadOptions opts = {});

//! Longest text format_entry writes for one line (with the newline).
inline constexpr std::size_t kMaxLogLine = 256;

//! Writes one line (with '\n') into out (>= kMaxLogLine bytes + name lengths); returns its length.
//! Noexcept and allocation-free, so the real-time trace writer can use it.
std::size_t format_entry(const LogEntry& e, std::string_view iface_name, std::size_t iface_width,
                         char* out) noexcept;

//! Formats the frame part alone (`123#DEADBEEF`) into out (>= 140 bytes); returns its length.
std::size_t format_frame(const CanFrame& f, char* out) noexcept;

//! Re-emits a whole log exactly (canonical candump text).
[[nodiscard]] std::string format_candump(const CandumpLog& log);

//! Writes log lines to a file through a large buffer (non-real-time side).
class CandumpWriter {
 public:
  //! Opens path for writing (truncates). @throws std::runtime_error naming the path and errno.
  explicit CandumpWriter(const std::string& path, std::size_t iface_width = 0);
  ~CandumpWriter();
  CandumpWriter(const CandumpWriter&) = delete;
  CandumpWriter& operator=(const CandumpWriter&) = delete;

  //! Appends one entry. @throws std::runtime_error on a write error.
  void write(const LogEntry& e, std::string_view iface_name);
  //! Flushes and closes; @throws std::runtime_error on a write error. Called by the destructor.
  void close();

 private:
  std::FILE* file_ = nullptr;
  std::string path_;
  std::size_t iface_width_;
};

}  // namespace ilcan::drivers
