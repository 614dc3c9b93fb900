// PEAK TRC reader, versions 1.0 to 1.3, 2.0 and 2.1 (grammar in trace_formats.hpp).
#include <string>
#include <vector>

#include "ilcan/drivers/error_frame.hpp"
#include "ilcan/drivers/trace_formats.hpp"
#include "trace_text.hpp"

namespace ilcan::drivers {
namespace detail {
namespace {

// Days from 1899-12-30 (the OLE date epoch of $STARTTIME) to 1970-01-01.
constexpr std::int64_t kOleToUnixDays = 25569;
constexpr std::int64_t kDayNs = 86'400'000'000'000;

// "<days>.<fraction of a day>" → ns since the epoch (UTC assumed), rounded to the microsecond.
bool parse_start_time(std::string_view s, std::int64_t& ns) noexcept {
  const std::size_t dot = s.find('.');
  const std::string_view whole = s.substr(0, dot);
  const std::string_view frac =
      dot == std::string_view::npos ? std::string_view{} : s.substr(dot + 1);
  std::uint32_t days = 0;
  // From 1970 to 2243 (ns since the epoch stay within half the range of int64).
  if (!parse_dec(whole, days) || frac.size() > 18 || days < kOleToUnixDays ||
      days > kOleToUnixDays + 100'000)
    return false;
  Int128 f = 0;
  Int128 div = 1;
  for (char c : frac) {
    if (c < '0' || c > '9') return false;
    f = f * 10 + (c - '0');
    div *= 10;
  }
  const auto day_ns = static_cast<std::int64_t>((f * kDayNs + div / 2) / div);
  ns = (static_cast<std::int64_t>(days) - kOleToUnixDays) * kDayNs + day_ns;
  ns = (ns + 500) / 1000 * 1000;
  return true;
}

class TrcParser final : public TextTraceParser {
 public:
  using TextTraceParser::TextTraceParser;

  void line(std::string_view text, std::size_t no) override {
    no_ = no;
    Fields f(text);
    const std::string_view first = f.peek();
    if (first.empty()) {
      ++log_.ignored_lines;
      return;
    }
    if (first[0] == ';') {
      header(Fields(text).rest());
      return;
    }
    if (cols_.empty()) choose_columns();
    if (!cols_.empty()) record(f);
  }

 private:

  void header(std::string_view t) {
    ++log_.ignored_lines;
    auto value = [&](std::string_view key, std::string_view& v) {
      if (!t.starts_with(key)) return false;
      v = Fields(t.substr(key.size())).peek();
      return true;
    };
    std::string_view v;
    if (value(";$FILEVERSION=", v)) {
      if (v == "1.1" || v == "1.2" || v == "1.3" || v == "2.0" || v == "2.1") {
        version_ = std::string(v);
      } else {
        bad("a file version 1.1, 1.2, 1.3, 2.0 or 2.1", v);
      }
    } else if (value(";$STARTTIME=", v)) {
      if (!parse_start_time(v, start_ns_))
        bad("a start time '<days since 1899-12-30, 25569..125569>.<fraction of a day>'", v);
    } else if (value(";$COLUMNS=", v)) {
      columns_line_.clear();
      for (std::size_t i = 0; i < v.size(); i += 2) {
        if (std::string_view("NOTBIdRLlD").find(v[i]) == std::string_view::npos ||
            (i + 1 < v.size() && v[i + 1] != ',')) {
          columns_line_.clear();
          return bad("column letters N,O,T,B,I,d,R,L,l,D separated by ','", v.substr(i));
        }
        columns_line_.push_back(v[i]);
      }
      const auto has = [&](char c) { return columns_line_.find(c) != std::string::npos; };
      if (!has('O') || !has('T') || !has('I') || !has('D') || (!has('L') && !has('l'))) {
        columns_line_.clear();
        bad("columns with at least O, T, I, L or l, and D", v);
      }
    }
  }

  void choose_columns() {
    v2_ = version_.starts_with("2.");
    if (version_.empty()) {
      cols_ = "NOIL";
    } else if (version_ == "1.1") {
      cols_ = "NOTIL";
    } else if (version_ == "1.2") {
      cols_ = "NOBTIL";
    } else if (version_ == "1.3") {
      cols_ = "NOBTIRL";
    } else if (!columns_line_.empty()) {
      cols_ = columns_line_;
      if (cols_.back() == 'D') cols_.pop_back();
    } else {
      cols_ = version_ == "2.0" ? "NOTIdl" : "NOTBIdRL";
    }
  }

  void record(Fields& f) {
    CanFrame fr;
    LogDirection dir = LogDirection::kNone;
    std::uint32_t bus = 1;
    std::int64_t t = 0;
    unsigned digits = 6;
    std::uint32_t count = 0;  // the L or l column
    bool length_is_dlc = true;
    std::string_view type = v2_ ? "" : "Rx";
    for (std::size_t c = 0; c < cols_.size(); ++c) {
      const char col = cols_[c];
      if (v2_ && !type.empty() && col != 'T' && type != "DT" && type != "RR" && type != "FD" &&
          type != "FB" && type != "FE" && type != "BI") {
        if (type == "ER") return error_record(f, c, t, digits);
        if (type == "ST" || type == "EC" || type == "EV") {
          ++log_.ignored_lines;
          return;
        }
        return bad("a record type DT, RR, FD, FB, FE, BI, ER, ST, EC or EV", type);
      }
      const std::string_view x = f.next();
      switch (col) {
        case 'N': {
          std::string_view n = x;
          if (!v2_ && n.ends_with(')')) n.remove_suffix(1);
          std::uint32_t v = 0;
          if (!parse_dec(n, v) || (!v2_ && !x.ends_with(')')))
            return bad(v2_ ? "a message number" : "a message number 'N)'", x);
          break;
        }
        case 'O': {
          std::int64_t ns = 0;
          if (!parse_decimal_ns(x, 1'000'000, false, ns, digits))
            return bad("a time offset in milliseconds 'MS[.FFF]'", x);
          if (__builtin_add_overflow(start_ns_, ns, &t))
            return bad("a time offset that ends before the year 2262", x);
          break;
        }
        case 'T':
          type = x;
          if (!v2_) {
            if (x == "Warng") {
              ++log_.ignored_lines;
              return;
            }
            if (x == "Error") return error_record(f, cols_.size(), t, digits);
            if (x != "Rx" && x != "Tx") return bad("a message type Rx, Tx, Warng or Error", x);
            dir = x == "Rx" ? LogDirection::kRx : LogDirection::kTx;
          }
          break;
        case 'B':
          if (!parse_dec(x, bus) || bus == 0) return bad("a bus number from 1", x);
          break;
        case 'I': {
          std::uint32_t id = 0;
          if (!parse_hex(x, id)) return bad("a hex identifier", x);
          if (!v2_ && x == "FFFFFFFF") {  // an error warning (bus light/heavy/off)
            ++log_.ignored_lines;
            return;
          }
          if (x.size() > 4) {
            if (id > kExtendedIdMask) return bad("a 29-bit identifier", x);
            fr.flags |= kExtended;
          } else if (id > kStandardIdMask) {
            return bad("an 11-bit identifier (longer ones have more than 4 digits)", x);
          }
          fr.id = id;
          break;
        }
        case 'd':
          if (x != "Rx" && x != "Tx") return bad("'Rx' or 'Tx'", x);
          dir = x == "Rx" ? LogDirection::kRx : LogDirection::kTx;
          break;
        case 'R':
          if (x.empty()) return bad("the reserved column", x);
          break;
        case 'L':
        case 'l':
          length_is_dlc = col == 'L';
          if (!parse_dec(x, count) || count > (length_is_dlc ? 15U : 64U))
            return bad(length_is_dlc ? "a DLC 0..15" : "a data length 0..64", x);
          break;
        default:
          break;
      }
    }
    const bool fd = type == "FD" || type == "FB" || type == "FE" || type == "BI";
    if (fd) {
      fr.flags |= kFd;
      fr.fd_flags = kFdf;
      if (type == "FB" || type == "BI") fr.fd_flags |= kBrs;
      if (type == "FE" || type == "BI") fr.fd_flags |= kEsi;
      if (length_is_dlc) {
        count = fd_dlc_to_len(static_cast<std::uint8_t>(count));
      } else if (!fd_len_valid(count)) {
        return bad("a CAN FD data length (0..8, 12, 16, 20, 24, 32, 48, 64)",
                   std::to_string(count));
      }
      fr.len = static_cast<std::uint8_t>(count);
    } else {
      if (count > (length_is_dlc ? 15U : 8U))
        return bad("a classic length 0..8", std::to_string(count));
      fr.len = static_cast<std::uint8_t>(std::min<std::uint32_t>(count, 8));
      if (count > 8) fr.len8_dlc = static_cast<std::uint8_t>(count);
    }
    if (type == "RR" || (!v2_ && f.peek() == "RTR")) {
      if (!v2_) f.next();
      fr.flags |= kRemote;
    } else if (!v2_ && version_.empty() && f.peek() == "ERROR") {  // 1.0 error frame
      return error_record(f, cols_.size(), t, digits);
    } else {
      for (std::size_t i = 0; i < fr.len; ++i) {
        const std::string_view b = f.next();
        std::uint32_t v = 0;
        if (b.size() != 2 || !parse_hex(b, v))
          return bad("data byte " + std::to_string(i + 1) + " of " + std::to_string(fr.len) +
                         " (two hex digits)",
                     b);
        fr.data[i] = static_cast<std::uint8_t>(v);
      }
    }
    if (!f.done()) return bad("the end of the line after the data", f.rest());
    push(fr, t, bus, dir, digits);
  }

  // An error frame; the columns from `c` on are not the usual ones. With five data bytes at
  // its end (error type, direction, position, receive and transmit error counters), the
  // counters are kept as SocketCAN does (data[6] tx, data[7] rx).
  void error_record(Fields& f, std::size_t c, std::int64_t t, unsigned digits) {
    std::uint32_t bus = 1;
    LogDirection dir = LogDirection::kNone;
    std::vector<std::uint32_t> bytes;
    bool first = true;
    while (!f.done()) {
      const std::string_view x = f.next();
      std::uint32_t v = 0;
      if (first && c < cols_.size() && cols_[c] == 'B' && parse_dec(x, v) && v >= 1) bus = v;
      first = false;
      if (x == "Rx" || x == "Tx") dir = x == "Rx" ? LogDirection::kRx : LogDirection::kTx;
      if (x.size() == 2 && parse_hex(x, v)) {
        bytes.push_back(v);
      } else {
        bytes.clear();
      }
    }
    CanFrame fr;
    fr.flags = kError;
    fr.id = kErrProt | kErrBusError;
    fr.len = 8;
    if (bytes.size() == 5) {
      fr.id |= kErrCnt;
      fr.data[7] = static_cast<std::uint8_t>(bytes[3]);
      fr.data[6] = static_cast<std::uint8_t>(bytes[4]);
    }
    push(fr, t, bus, dir, digits);
  }

  void push(const CanFrame& fr, std::int64_t t, std::uint32_t bus, LogDirection dir,
            unsigned digits) {
    add_frame(LogEntry::frame_entry(fr, t, channels_.iface(log_, bus), dir, digits > 6 ? 9 : 6));
  }

  std::string version_;       // "" (1.0), "1.1", ..., "2.1"
  std::string columns_line_;  // the letters of ;$COLUMNS=
  std::string cols_;          // the columns before the data, chosen at the first record
  bool v2_ = false;
  std::int64_t start_ns_ = 0;
};

}  // namespace

CandumpLog read_trc_file(const std::string& path, ReadOptions opts) {
  return read_text_trace<TrcParser>(path, opts, 40);  // a record without data is about 40 bytes
}

CandumpLog stream_trc_file(const std::string& path, ReadOptions opts, const EntrySink& on_batch) {
  return stream_text_trace<TrcParser>(path, opts, on_batch);
}

}  // namespace detail

CandumpLog parse_trc(std::string_view text, std::string_view name, ReadOptions opts) {
  return detail::parse_text_trace<detail::TrcParser>(text, name, opts);
}

}  // namespace ilcan::drivers
