// Internals shared by the ASC and TRC readers (not installed): lines of a text or a file read
// in chunks, fields of a line, numbers, and the malformed-line policy of the candump reader.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <string>
#include <string_view>

#include "ilcan/drivers/candump_log.hpp"

namespace ilcan::drivers::detail {

//! 128-bit integer (GCC and Clang) for exact time arithmetic.
__extension__ using Int128 = __int128;

//! A file descriptor closed with its owner.
struct Fd {
  int fd = -1;
  Fd() = default;
  Fd(const Fd&) = delete;
  Fd& operator=(const Fd&) = delete;
  ~Fd();
};

//! std::runtime_error "trace: cannot <what> '<path>': <errno text>".
[[noreturn]] void throw_errno(const char* what, const std::string& path, int err);

//! Receives the lines of a text, without their '\n' (and a '\r' before it).
class LineHandler {
 public:
  virtual ~LineHandler() = default;
  //! One line; `no` is its 1-based number.
  virtual void line(std::string_view text, std::size_t no) = 0;
};

//! Calls h.line for every line of text (a last line without '\n' included).
//! @throws CandumpError naming `name` on a NUL or other binary byte (not a text trace).
void split_lines(std::string_view text, std::string_view name, LineHandler& h);

//! The same for a file read in 256 KiB chunks (a pipe too).
//! @throws std::runtime_error naming the path and errno, CandumpError on binary data or a line
//! longer than 16 MiB.
void read_lines(const std::string& path, LineHandler& h);

//! Reserves log.entries for a file of the given size whose lines are at least min_line bytes
//! (address space only: untouched pages are never faulted in), asking for huge pages.
void reserve_for_file(CandumpLog& log, const std::string& path, std::size_t min_line);

//! Fields of one line, separated by blanks (spaces or tabs).
class Fields {
 public:
  explicit Fields(std::string_view s) noexcept : s_(s) {}
  //! The next field, or an empty view at the end of the line.
  std::string_view next() noexcept;
  //! The next field without consuming it.
  [[nodiscard]] std::string_view peek() const noexcept;
  //! The rest of the line after blanks.
  [[nodiscard]] std::string_view rest() const noexcept;
  [[nodiscard]] bool done() const noexcept { return rest().empty(); }

 private:
  std::string_view s_;
  std::size_t pos_ = 0;
};

//! Hex digits of s as a number (1..8 digits, either case); false when s is not that.
[[nodiscard]] bool parse_hex(std::string_view s, std::uint32_t& v) noexcept;
//! Decimal digits of s (1..9 digits); false otherwise.
[[nodiscard]] bool parse_dec(std::string_view s, std::uint32_t& v) noexcept;
//! "S[.F]" (S 1..12 digits, F 0..9 digits; `frac_required`: at least one) as `scale_ns`
//! nanoseconds per unit of S, exact: seconds scale 1e9, milliseconds 1e6. Sets digits to the
//! number of decimal digits of the value in seconds after the point (for LogEntry: 6 or 9).
[[nodiscard]] bool parse_decimal_ns(std::string_view s, std::int64_t scale_ns, bool frac_required,
                                    std::int64_t& ns, unsigned& frac_digits) noexcept;

//! Nanoseconds since 1970-01-01 of a civil UTC date and time of day.
[[nodiscard]] std::int64_t civil_to_ns(int year, unsigned month, unsigned day,
                                       std::int64_t ns_of_day) noexcept;

//! `'field'` or "end of line", for messages (at most 24 characters of the field).
[[nodiscard]] std::string quote_field(std::string_view field);

//! The malformed-line policy of the candump reader: throws CandumpError(file, line,
//! message), or with opts.skip_bad counts the line in log.bad_lines and keeps the first
//! opts.max_bad_messages messages.
void bad_line(CandumpLog& log, const ReadOptions& opts, std::string_view file, std::size_t line,
              const std::string& message);

//! Index of interface "can<channel-1>" in log.interfaces, added on first use (channel >= 1).
[[nodiscard]] std::uint16_t channel_iface(CandumpLog& log, std::uint32_t channel);

//! channel_iface with the answers for channels 1..255 remembered (no string per frame).
class ChannelMap {
 public:
  [[nodiscard]] std::uint16_t iface(CandumpLog& log, std::uint32_t channel) {
    if (channel >= known_.size()) return channel_iface(log, channel);
    if (known_[channel] == 0)
      known_[channel] = static_cast<std::uint32_t>(channel_iface(log, channel)) + 1;
    return static_cast<std::uint16_t>(known_[channel] - 1);
  }

 private:
  std::array<std::uint32_t, 256> known_{};  // index + 1; 0: not asked yet
};

//! What the ASC and TRC parsers share: the log they fill, the file's name (for messages) and
//! the options, the number of the line being parsed, channel → interface, and the
//! malformed-line message "expected <what> but found <field>".
class TextTraceParser : public LineHandler {
 public:
  TextTraceParser(CandumpLog& log, std::string_view file, const ReadOptions& opts)
      : log_(log), file_(file), opts_(opts) {}

 protected:
  //! Appends a frame entry of the line being parsed, its timestamp checked against the
  //! previous frame's (CandumpLog::time_steps).
  void add_frame(const LogEntry& e) {
    const std::int64_t t = e.t_ns();
    log_.time_steps.step(t, previous_ns_, no_);
    previous_ns_ = t;
    log_.entries.push_back(e);
  }
  void bad(const std::string& expected, std::string_view found) {
    bad_line(log_, opts_, file_, no_, "expected " + expected + " but found " + quote_field(found));
  }

  CandumpLog& log_;
  ChannelMap channels_;
  std::string_view file_;
  ReadOptions opts_;
  std::size_t no_ = 0;  //!< the line being parsed (1-based)
  std::int64_t previous_ns_ = std::numeric_limits<std::int64_t>::min();  //!< last frame's
};

//! A whole text through a TextTraceParser.
template <class Parser>
[[nodiscard]] CandumpLog parse_text_trace(std::string_view text, std::string_view name,
                                          const ReadOptions& opts) {
  CandumpLog log;
  Parser p(log, name, opts);
  split_lines(text, name, p);
  return log;
}

//! A file read in chunks through a TextTraceParser; entries reserved for lines of at least
//! min_line bytes.
template <class Parser>
[[nodiscard]] CandumpLog read_text_trace(const std::string& path, const ReadOptions& opts,
                                         std::size_t min_line) {
  CandumpLog log;
  reserve_for_file(log, path, min_line);
  Parser p(log, path, opts);
  read_lines(path, p);
  return log;
}

//! Entries a streamed ASC or TRC file hands on per batch (≈ 0.4 MB of LogEntry).
inline constexpr std::size_t kTextBatchEntries = 8192;

//! A file read in chunks through a TextTraceParser, its entries handed to on_batch every
//! kTextBatchEntries lines' worth (and the rest at the end) instead of kept: memory stays at
//! one batch whatever the file's size. Returns the log without its entries.
template <class Parser>
CandumpLog stream_text_trace(const std::string& path, const ReadOptions& opts,
                             const EntrySink& on_batch) {
  CandumpLog log;
  log.entries.reserve(kTextBatchEntries);
  Parser p(log, path, opts);
  struct Batches final : LineHandler {
    Batches(LineHandler& i, CandumpLog& l, const EntrySink& s) : inner(i), log(l), sink(s) {}
    void line(std::string_view text, std::size_t no) override {
      inner.line(text, no);
      if (log.entries.size() >= kTextBatchEntries) {
        sink(log);
        log.entries.clear();
      }
    }
    LineHandler& inner;
    CandumpLog& log;
    const EntrySink& sink;
  } batches(p, log, on_batch);
  read_lines(path, batches);
  if (!log.entries.empty()) on_batch(log);
  log.entries.clear();
  log.entries.shrink_to_fit();
  return log;
}

}  // namespace ilcan::drivers::detail
