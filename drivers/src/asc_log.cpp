// Vector ASC reader (grammar in trace_formats.hpp).
#include <array>
#include <cstring>
#include <string>

#include "ilcan/drivers/error_frame.hpp"
#include "ilcan/drivers/trace_formats.hpp"
#include "trace_text.hpp"

namespace ilcan::drivers {
namespace detail {
namespace {

bool iequal(std::string_view a, std::string_view b) noexcept {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i) {
    auto l = [](char c) { return (c >= 'A' && c <= 'Z') ? static_cast<char>(c + 32) : c; };
    if (l(a[i]) != l(b[i])) return false;
  }
  return true;
}

// English month names and the German ones that differ (CANoe in a German locale).
unsigned month_number(std::string_view m) noexcept {
  static constexpr std::array<std::string_view, 12> kEn{"jan", "feb", "mar", "apr", "may", "jun",
                                                        "jul", "aug", "sep", "oct", "nov", "dec"};
  for (unsigned i = 0; i < 12; ++i)
    if (iequal(m, kEn[i])) return i + 1;
  if (iequal(m, "mai")) return 5;
  if (iequal(m, "okt")) return 10;
  if (iequal(m, "dez")) return 12;
  if (m == "M\xC3\xA4r" || m == "M\xE4r" || iequal(m, "mrz")) return 3;
  return 0;
}

constexpr const char* kDateForm =
    "a date '<weekday> <month> <day> <hh:mm:ss[.fff]> [am|pm] <year>'";

// "<weekday> <month> <day> <hh:mm:ss[.fff]> [am|pm] <year>" (the weekday optional) → ns UTC.
bool parse_date(Fields f, std::int64_t& ns) noexcept {
  std::string_view m = f.next();
  if (month_number(m) == 0) m = f.next();  // the weekday
  const unsigned month = month_number(m);
  std::uint32_t day = 0;
  if (month == 0 || !parse_dec(f.next(), day) || day < 1 || day > 31) return false;
  const std::string_view clock = f.next();
  std::uint32_t h = 0;
  std::uint32_t mi = 0;
  if (clock.size() < 8 || clock[2] != ':' || clock[5] != ':' || !parse_dec(clock.substr(0, 2), h) ||
      !parse_dec(clock.substr(3, 2), mi) || h > 23 || mi > 59)
    return false;
  std::int64_t sec_ns = 0;
  unsigned digits = 0;
  if (!parse_decimal_ns(clock.substr(6), 1'000'000'000, false, sec_ns, digits) ||
      sec_ns >= 61'000'000'000)
    return false;
  std::string_view next = f.next();
  if (iequal(next, "am") || iequal(next, "pm")) {
    if (h < 1 || h > 12) return false;
    h = (h % 12) + (iequal(next, "pm") ? 12 : 0);
    next = f.next();
  }
  std::uint32_t year = 0;
  if (next.size() != 4 || !parse_dec(next, year) || year < 1970 || year > 2261 || !f.done())
    return false;
  ns = civil_to_ns(static_cast<int>(year), month, day,
                   (std::int64_t{h} * 3600 + std::int64_t{mi} * 60) * 1'000'000'000 + sec_ns);
  return true;
}

class AscParser final : public TextTraceParser {
 public:
  using TextTraceParser::TextTraceParser;

  void line(std::string_view text, std::size_t no) override {
    no_ = no;
    Fields f(text);
    const std::string_view first = f.next();
    if (first.empty() || first.starts_with("//")) {
      ++log_.ignored_lines;
      return;
    }
    if (first[0] >= '0' && first[0] <= '9') {
      event(first, f);
      return;
    }
    if (iequal(first, "date")) {
      std::int64_t ns = 0;
      if (!parse_date(f, ns)) return bad("after 'date' " + std::string(kDateForm), f.rest());
      if (!trigger_seen_) start_ns_ = ns;
    } else if (iequal(first, "base")) {
      const std::string_view b = f.next();
      if (iequal(b, "hex")) {
        base_ = 16;
      } else if (iequal(b, "dec")) {
        base_ = 10;
      } else {
        return bad("'hex' or 'dec' after 'base'", b);
      }
      if (!f.done()) {
        const std::string_view t = f.next();
        const std::string_view mode = f.next();
        if (!iequal(t, "timestamps") || !(iequal(mode, "absolute") || iequal(mode, "relative")) ||
            !f.done())
          return bad("'timestamps absolute' or 'timestamps relative' after the base", t);
        relative_ = iequal(mode, "relative");
      }
    } else if (iequal(first, "internal") || iequal(first, "no")) {
      if (iequal(first, "no") && !iequal(f.next(), "internal"))
        return bad("'no internal events logged'", text);
      if (!iequal(f.next(), "events") || !iequal(f.next(), "logged") || !f.done())
        return bad("'[no] internal events logged'", text);
    } else if (iequal(first, "begin")) {
      if (!iequal(f.next(), "triggerblock")) return bad("'Begin Triggerblock'", text);
      trigger_seen_ = true;
      last_ns_ = 0;
      if (!f.done()) {
        std::int64_t ns = 0;
        if (!parse_date(f, ns))
          return bad("after 'Begin Triggerblock' nothing or " + std::string(kDateForm), f.rest());
        start_ns_ = ns;
      }
    } else if (iequal(first, "end")) {
      if (!iequal(f.next(), "triggerblock") || !f.done()) return bad("'End TriggerBlock'", text);
    } else {
      return bad(
          "an ASC line (a timestamped event, date, base, [no] internal events logged, Begin/End "
          "Triggerblock or a // comment)",
          first);
    }
    ++log_.ignored_lines;
  }

 private:

  bool number(std::string_view s, std::uint32_t& v) const noexcept {
    return base_ == 16 ? parse_hex(s, v) : parse_dec(s, v);
  }

  // <id>[x]: standard or extended identifier.
  bool ident(std::string_view s, CanFrame& fr) const noexcept {
    bool ext = false;
    if (!s.empty() && (s.back() == 'x' || s.back() == 'X')) {
      ext = true;
      s.remove_suffix(1);
    }
    std::uint32_t id = 0;
    if (!number(s, id) || id > (ext ? kExtendedIdMask : kStandardIdMask)) return false;
    fr.id = id;
    if (ext) fr.flags |= kExtended;
    return true;
  }

  void event(std::string_view stamp, Fields f) {
    std::int64_t t = 0;
    unsigned digits = 0;
    if (!parse_decimal_ns(stamp, 1'000'000'000, true, t, digits))
      return bad("a timestamp in seconds 'S.FFFFFF'", stamp);
    const std::string_view ch = f.next();
    std::uint32_t channel = 0;
    CanFrame fr;
    LogDirection dir = LogDirection::kNone;
    bool ok = false;
    if (ch == "CANFD") {
      ok = fd_frame(f, channel, fr, dir);
    } else if (parse_dec(ch, channel)) {
      const std::string_view what = f.peek();
      if (iequal(what.substr(0, std::min<std::size_t>(what.size(), 10)), "errorframe")) {
        if (channel == 0) return bad("a channel number from 1", ch);
        error_frame(fr);
        ok = true;
      } else {
        Fields look = f;
        look.next();
        const std::string_view d = look.next();
        if (d != "Rx" && d != "Tx") {  // not a frame: an event on a channel
          ++log_.ignored_lines;
          std::int64_t at = 0;
          if (!advance(t, at)) bad("a time before the year 2262", stamp);
          return;
        }
        if (channel == 0) return bad("a channel number from 1", ch);
        ok = classic_frame(f, fr, dir);
      }
    } else {  // "Start of measurement", statistics, trigger, ...
      ++log_.ignored_lines;
      std::int64_t at = 0;
      if (!advance(t, at)) bad("a time before the year 2262", stamp);
      return;
    }
    if (!ok) return;
    std::int64_t at = 0;
    if (!advance(t, at)) return bad("a time before the year 2262", stamp);
    LogEntry e =
        LogEntry::frame_entry(fr, at, channels_.iface(log_, channel), dir, digits > 6 ? 9 : 6);
    e.name_width = 0;
    add_frame(e);
  }

  // The event's time since the epoch into at; false when it overflows (year 2262).
  bool advance(std::int64_t t, std::int64_t& at) noexcept {
    std::int64_t offset = t;
    if (relative_ && __builtin_add_overflow(last_ns_, t, &offset)) return false;
    if (__builtin_add_overflow(start_ns_, offset, &at)) return false;
    last_ns_ = offset;
    return true;
  }

  static void error_frame(CanFrame& fr) noexcept {
    fr = CanFrame{};
    fr.flags = kError;
    fr.id = kErrProt | kErrBusError;
    fr.len = 8;
  }

  static LogDirection direction(std::string_view d) noexcept {
    return d == "Rx" ? LogDirection::kRx : LogDirection::kTx;
  }

  // <id>[x] Rx|Tx d <dlc> <data...> [Name = value ...] | <id>[x] Rx|Tx r [<dlc>]
  bool classic_frame(Fields& f, CanFrame& fr, LogDirection& dir) {
    const std::string_view id = f.next();
    if (!ident(id, fr)) {
      bad(std::string("an identifier (") + (base_ == 16 ? "hex" : "decimal") +
              ", 'x' after a 29-bit one)",
          id);
      return false;
    }
    dir = direction(f.next());
    const std::string_view kind = f.next();
    std::uint32_t dlc = 0;
    if (kind == "r" || kind == "R") {
      fr.flags |= kRemote;
      if (!f.done() && number(f.peek(), dlc)) {
        f.next();
        if (dlc > 15) {
          bad("a DLC 0..15", f.rest());
          return false;
        }
        fr.len = static_cast<std::uint8_t>(std::min<std::uint32_t>(dlc, 8));
        if (dlc > 8) fr.len8_dlc = static_cast<std::uint8_t>(dlc);
      }
      return attributes(f);
    }
    if (kind != "d" && kind != "D") {
      bad("'d' (data) or 'r' (remote) after the direction", kind);
      return false;
    }
    const std::string_view d = f.next();
    if (!number(d, dlc) || dlc > 15) {
      bad("a DLC 0..15", d);
      return false;
    }
    fr.len = static_cast<std::uint8_t>(std::min<std::uint32_t>(dlc, 8));
    if (dlc > 8) fr.len8_dlc = static_cast<std::uint8_t>(dlc);
    return data(f, fr) && attributes(f);
  }

  bool data(Fields& f, CanFrame& fr) {
    for (std::size_t i = 0; i < fr.len; ++i) {
      const std::string_view b = f.next();
      std::uint32_t v = 0;
      if (b.size() > (base_ == 16 ? 2U : 3U) || !number(b, v) || v > 255) {
        bad("data byte " + std::to_string(i + 1) + " of " + std::to_string(fr.len), b);
        return false;
      }
      fr.data[i] = static_cast<std::uint8_t>(v);
    }
    return true;
  }

  // After a classic frame: nothing, or "Name = value" attributes (Length = ..., BitCount = ...).
  bool attributes(Fields& f) {
    if (f.done()) return true;
    Fields look = f;
    const std::string_view name = look.next();
    if (look.next() == "=") return true;
    bad("the end of the line or 'Name = value' attributes after the data", name);
    return false;
  }

  // CANFD <ch> Rx|Tx <id>[x] [<name>] <brs> <esi> <dlc> <length> <data...> [numbers]
  bool fd_frame(Fields& f, std::uint32_t& channel, CanFrame& fr, LogDirection& dir) {
    const std::string_view ch = f.next();
    if (!parse_dec(ch, channel) || channel == 0) {
      bad("a channel number from 1 after 'CANFD'", ch);
      return false;
    }
    const std::string_view d = f.next();
    if (d != "Rx" && d != "Tx") {
      bad("'Rx' or 'Tx'", d);
      return false;
    }
    dir = direction(d);
    const std::string_view id = f.next();
    if (iequal(id.substr(0, std::min<std::size_t>(id.size(), 10)), "errorframe")) {
      error_frame(fr);
      return true;
    }
    if (!ident(id, fr)) {
      bad("an identifier ('x' after a 29-bit one)", id);
      return false;
    }
    fr.flags |= kFd;
    fr.fd_flags = kFdf;
    std::string_view brs = f.next();
    if (brs != "0" && brs != "1") brs = f.next();  // the symbolic name
    const std::string_view esi = f.next();
    if ((brs != "0" && brs != "1") || (esi != "0" && esi != "1")) {
      bad("the BRS and ESI flags '0'/'1' after the identifier [and name]", brs);
      return false;
    }
    if (brs == "1") fr.fd_flags |= kBrs;
    if (esi == "1") fr.fd_flags |= kEsi;
    std::uint32_t dlc = 0;
    std::uint32_t len = 0;
    const std::string_view dt = f.next();
    const std::string_view lt = f.next();
    if (!parse_hex(dt, dlc) || dlc > 15 || !parse_dec(lt, len) ||
        len != fd_dlc_to_len(static_cast<std::uint8_t>(dlc))) {
      bad("a DLC 0..f and the data length it stands for, e.g. 'd 12'", dt);
      return false;
    }
    fr.len = static_cast<std::uint8_t>(len);
    if (!data(f, fr)) return false;
    for (int n = 0; !f.done(); ++n) {  // duration, length, flags, CRC, bit timings
      std::uint32_t v = 0;
      const std::string_view x = f.next();
      if (n >= 8 || !parse_hex(x, v)) {
        bad("at most 8 numeric fields after the FD data", x);
        return false;
      }
    }
    return true;
  }

  int base_ = 16;
  bool relative_ = false;
  bool trigger_seen_ = false;
  std::int64_t start_ns_ = 0;  // the measurement's start [ns since the epoch, UTC]
  std::int64_t last_ns_ = 0;   // the last event's offset from the start [ns]
};

}  // namespace

CandumpLog read_asc_file(const std::string& path, ReadOptions opts) {
  return read_text_trace<AscParser>(path, opts, 40);  // "<t> 1  123  Rx d 0" is 40 bytes with its padding
}

CandumpLog stream_asc_file(const std::string& path, ReadOptions opts, const EntrySink& on_batch) {
  return stream_text_trace<AscParser>(path, opts, on_batch);
}

}  // namespace detail

CandumpLog parse_asc(std::string_view text, std::string_view name, ReadOptions opts) {
  return detail::parse_text_trace<detail::AscParser>(text, name, opts);
}

}  // namespace ilcan::drivers
