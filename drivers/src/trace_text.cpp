// Lines, fields and numbers of text traces (ASC, TRC); the reader entry point and detection.
#include "trace_text.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstring>
#include <limits>
#include <memory>
#include <stdexcept>
#include <string>

#include "candump_detail.hpp"
#include "ilcan/drivers/trace_formats.hpp"

namespace ilcan::drivers {
namespace detail {
namespace {

constexpr std::size_t kChunk = std::size_t{1} << 18U;     // read size [bytes]
constexpr std::size_t kMaxLine = std::size_t{16} << 20U;  // longest line [bytes]

bool blank(char c) noexcept { return c == ' ' || c == '\t'; }

bool binary(char c) noexcept {
  const auto u = static_cast<unsigned char>(c);
  return (u < 0x20 && c != '\n' && c != '\r' && c != '\t') || u == 0x7F;
}

// Hands [begin, end) (complete lines, no '\n' at the end) to h, checking for binary bytes.
void emit(std::string_view name, std::string_view text, std::size_t& no, LineHandler& h) {
  std::size_t pos = 0;
  while (pos <= text.size()) {
    const std::size_t nl = text.find('\n', pos);
    std::string_view line =
        text.substr(pos, (nl == std::string_view::npos ? text.size() : nl) - pos);
    ++no;
    for (char c : line) {
      if (binary(c)) [[unlikely]]
        throw CandumpError(std::string(name), no,
                           "expected a line of text but found binary data (not a text trace)");
    }
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    h.line(line, no);
    if (nl == std::string_view::npos) break;
    pos = nl + 1;
  }
}

}  // namespace

Fd::~Fd() {
  if (fd >= 0) ::close(fd);
}

void throw_errno(const char* what, const std::string& path, int err) {
  throw std::runtime_error(std::string("trace: cannot ") + what + " '" + path +
                           "': " + errno_text(err));
}

void split_lines(std::string_view text, std::string_view name, LineHandler& h) {
  std::size_t no = 0;
  if (text.empty()) return;
  if (text.back() == '\n') text.remove_suffix(1);
  emit(name, text, no, h);
}

void read_lines(const std::string& path, LineHandler& h) {
  Fd file;
  file.fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (file.fd < 0) throw_errno("open", path, errno);
  ::posix_fadvise(file.fd, 0, 0, POSIX_FADV_SEQUENTIAL);
  std::string buf;  // the unfinished last line, then a chunk behind it
  std::unique_ptr<char[]> chunk(new char[kChunk]);
  std::size_t no = 0;
  for (;;) {
    const ssize_t got = ::read(file.fd, chunk.get(), kChunk);
    if (got < 0) {
      if (errno == EINTR) continue;
      throw_errno("read", path, errno);
    }
    if (got == 0) break;
    buf.append(chunk.get(), static_cast<std::size_t>(got));
    const std::size_t last_nl = buf.rfind('\n');
    if (last_nl == std::string::npos) {
      if (buf.size() > kMaxLine)
        throw CandumpError(path, no + 1, "expected a line end within 16 MiB (not a text trace)");
      continue;
    }
    emit(path, std::string_view(buf).substr(0, last_nl), no, h);
    buf.erase(0, last_nl + 1);
  }
  if (!buf.empty()) emit(path, buf, no, h);
}

void reserve_for_file(CandumpLog& log, const std::string& path, std::size_t min_line) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0 || !S_ISREG(st.st_mode)) return;
  log.entries.reserve(static_cast<std::size_t>(st.st_size) / min_line + 16);
  advise_huge_pages(log.entries.data(), log.entries.capacity() * sizeof(LogEntry));
}

std::string_view Fields::next() noexcept {
  while (pos_ < s_.size() && blank(s_[pos_])) ++pos_;
  const std::size_t b = pos_;
  while (pos_ < s_.size() && !blank(s_[pos_])) ++pos_;
  return s_.substr(b, pos_ - b);
}

std::string_view Fields::peek() const noexcept {
  Fields copy = *this;
  return copy.next();
}

std::string_view Fields::rest() const noexcept {
  std::size_t p = pos_;
  while (p < s_.size() && blank(s_[p])) ++p;
  return s_.substr(p);
}

bool parse_hex(std::string_view s, std::uint32_t& v) noexcept {
  if (s.empty() || s.size() > 8) return false;
  std::uint32_t acc = 0;
  for (char c : s) {
    unsigned d = 0;
    if (c >= '0' && c <= '9') {
      d = static_cast<unsigned>(c - '0');
    } else if (c >= 'A' && c <= 'F') {
      d = static_cast<unsigned>(c - 'A' + 10);
    } else if (c >= 'a' && c <= 'f') {
      d = static_cast<unsigned>(c - 'a' + 10);
    } else {
      return false;
    }
    acc = (acc << 4U) | d;
  }
  v = acc;
  return true;
}

bool parse_dec(std::string_view s, std::uint32_t& v) noexcept {
  if (s.empty() || s.size() > 9) return false;
  std::uint32_t acc = 0;
  for (char c : s) {
    if (c < '0' || c > '9') return false;
    acc = acc * 10 + static_cast<std::uint32_t>(c - '0');
  }
  v = acc;
  return true;
}

bool parse_decimal_ns(std::string_view s, std::int64_t scale_ns, bool frac_required,
                      std::int64_t& ns, unsigned& frac_digits) noexcept {
  const std::size_t dot = s.find('.');
  const std::string_view whole = s.substr(0, dot);
  const std::string_view frac =
      dot == std::string_view::npos ? std::string_view{} : s.substr(dot + 1);
  if (whole.empty() || whole.size() > 12) return false;
  if (dot != std::string_view::npos && frac.empty()) return false;
  if (frac_required && frac.empty()) return false;
  if (frac.size() > 9) return false;
  std::int64_t w = 0;
  for (char c : whole) {
    if (c < '0' || c > '9') return false;
    w = w * 10 + (c - '0');
  }
  if (w > std::numeric_limits<std::int64_t>::max() / 2 / scale_ns) return false;  // no overflow
  std::int64_t f = 0;
  std::int64_t div = 1;
  for (char c : frac) {
    if (c < '0' || c > '9') return false;
    f = f * 10 + (c - '0');
    div *= 10;
  }
  // Exact when scale_ns * f / div is whole (at most 9 digits in seconds); else rounded.
  const Int128 fr = static_cast<Int128>(f) * scale_ns;
  ns = w * scale_ns + static_cast<std::int64_t>((fr + div / 2) / div);
  // Digits after the point in seconds: frac digits plus the decades of scale below 1 s.
  unsigned decades = 0;
  for (std::int64_t k = scale_ns; k < 1'000'000'000; k *= 10) ++decades;
  frac_digits = static_cast<unsigned>(frac.size()) + decades;
  return true;
}

std::int64_t civil_to_ns(int year, unsigned month, unsigned day, std::int64_t ns_of_day) noexcept {
  // Howard Hinnant's days_from_civil.
  const int y = year - (month <= 2 ? 1 : 0);
  const int era = (y >= 0 ? y : y - 399) / 400;
  const auto yoe = static_cast<unsigned>(y - era * 400);
  const unsigned doy = (153 * (month > 2 ? month - 3 : month + 9) + 2) / 5 + day - 1;
  const unsigned doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
  const std::int64_t days = static_cast<std::int64_t>(era) * 146097 + doe - 719468;
  return days * 86'400'000'000'000 + ns_of_day;
}

std::string quote_field(std::string_view field) {
  if (field.empty()) return "end of line";
  std::string s = "'";
  for (std::size_t i = 0; i < field.size() && i < 24; ++i) {
    const auto c = static_cast<unsigned char>(field[i]);
    s += (c < 0x20 || c >= 0x7F) ? '?' : static_cast<char>(c);
  }
  if (field.size() > 24) s += "...";
  return s + "'";
}

void bad_line(CandumpLog& log, const ReadOptions& opts, std::string_view file, std::size_t line,
              const std::string& message) {
  if (!opts.skip_bad) throw CandumpError(std::string(file), line, message);
  ++log.bad_lines;
  if (log.bad_line_messages.size() < opts.max_bad_messages)
    log.bad_line_messages.push_back(std::string(file) + ":" + std::to_string(line) + ": " +
                                    message);
}

std::uint16_t channel_iface(CandumpLog& log, std::uint32_t channel) {
  const std::string name = "can" + std::to_string(channel - 1);
  for (std::size_t i = 0; i < log.interfaces.size(); ++i)
    if (log.interfaces[i] == name) return static_cast<std::uint16_t>(i);
  log.interfaces.push_back(name);
  log.iface_width = std::max(log.iface_width, name.size());
  return static_cast<std::uint16_t>(log.interfaces.size() - 1);
}

}  // namespace detail

std::string_view trace_format_name(TraceFormat f) noexcept {
  switch (f) {
    case TraceFormat::kAsc:
      return "ASC";
    case TraceFormat::kTrc:
      return "TRC";
    case TraceFormat::kBlf:
      return "BLF";
    case TraceFormat::kCandump:
      break;
  }
  return "candump";
}

TraceFormat detect_trace_format(std::string_view path, std::string_view head) noexcept {
  auto ends_with = [&](std::string_view ext) {
    if (path.size() < ext.size()) return false;
    for (std::size_t i = 0; i < ext.size(); ++i)
      if (std::tolower(static_cast<unsigned char>(path[path.size() - ext.size() + i])) != ext[i])
        return false;
    return true;
  };
  if (ends_with(".asc")) return TraceFormat::kAsc;
  if (ends_with(".trc")) return TraceFormat::kTrc;
  if (ends_with(".blf") || head.starts_with("LOGG")) return TraceFormat::kBlf;
  std::size_t i = 0;
  while (i < head.size() &&
         (head[i] == ' ' || head[i] == '\t' || head[i] == '\r' || head[i] == '\n'))
    ++i;
  head.remove_prefix(i);
  if (head.empty() || head[0] == '(' || head.starts_with("DROPCOUNT")) return TraceFormat::kCandump;
  if (head[0] == ';') return TraceFormat::kTrc;
  for (std::string_view k : {"date ", "base ", "Begin ", "internal ", "no internal ", "//"})
    if (head.starts_with(k)) return TraceFormat::kAsc;
  return TraceFormat::kCandump;
}

namespace detail {
CandumpLog read_asc_file(const std::string& path, ReadOptions opts);
CandumpLog read_trc_file(const std::string& path, ReadOptions opts);
CandumpLog stream_asc_file(const std::string& path, ReadOptions opts, const EntrySink& on_batch);
CandumpLog stream_trc_file(const std::string& path, ReadOptions opts, const EntrySink& on_batch);
CandumpLog read_blf_file(const std::string& path, ReadOptions opts);
CandumpLog stream_blf_file(const std::string& path, ReadOptions opts, const EntrySink& on_batch);
}  // namespace detail

namespace {

TraceFormat format_of(const std::string& path) {
  std::string head;
  detail::Fd file;
  file.fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (file.fd < 0) detail::throw_errno("open", path, errno);
  struct stat st {};
  if (::fstat(file.fd, &st) != 0) detail::throw_errno("stat", path, errno);
  if (S_ISREG(st.st_mode)) {  // a pipe cannot be read twice: its name decides
    head.resize(4096);
    const ssize_t got = ::pread(file.fd, head.data(), head.size(), 0);
    if (got < 0) detail::throw_errno("read", path, errno);
    head.resize(static_cast<std::size_t>(got));
  }
  return detect_trace_format(path, head);
}

}  // namespace

CandumpLog read_trace_file(const std::string& path, ReadOptions opts, TraceFormat* format) {
  const TraceFormat f = format_of(path);
  if (format != nullptr) *format = f;
  switch (f) {
    case TraceFormat::kAsc:
      return detail::read_asc_file(path, opts);
    case TraceFormat::kTrc:
      return detail::read_trc_file(path, opts);
    case TraceFormat::kBlf:
      return detail::read_blf_file(path, opts);
    case TraceFormat::kCandump:
      break;
  }
  return read_candump_file(path, opts);
}

CandumpLog stream_trace_file(const std::string& path, const EntrySink& on_batch,
                             ReadOptions opts, TraceFormat* format) {
  const TraceFormat f = format_of(path);
  if (format != nullptr) *format = f;
  if (f == TraceFormat::kCandump) return stream_candump_file(path, on_batch, opts);
  if (f == TraceFormat::kBlf) return detail::stream_blf_file(path, opts, on_batch);
  return f == TraceFormat::kAsc ? detail::stream_asc_file(path, opts, on_batch)
                                : detail::stream_trc_file(path, opts, on_batch);
}

}  // namespace ilcan::drivers
