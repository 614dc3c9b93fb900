// Trace files other than candump's, read into the same CandumpLog: Vector ASC and PEAK TRC
// (versions 1.0 to 1.3, 2.0 and 2.1), and the one entry point every trace command uses.
//
// Vector ASC (CANoe/CANalyzer "ASCII logging", as python-can's ASCWriter writes it too):
//   date <weekday> <month> <day> <hh:mm:ss[.fff]> [am|pm] <year>
//   base hex|dec  timestamps absolute|relative
//   [no] internal events logged
//   // comment                                   (also "// version 13.0.0")
//   Begin Triggerblock [<the same date form>]
//   <t> <ch> <id>[x] Rx|Tx d <dlc> <data...> [Name = value ...]
//   <t> <ch> <id>[x] Rx|Tx r [<dlc>]
//   <t> <ch> ErrorFrame [...]
//   <t> CANFD <ch> Rx|Tx <id>[x] [<symbolic name>] <brs> <esi> <dlc> <length> <data...> [fields]
//   <t> <anything else>                          (an event: statistics, status, J1939, ...)
//   End TriggerBlock
// <t> is seconds with 1..9 fractional digits since the trigger block's start ("timestamps
// absolute"), or since the previous event ("timestamps relative"). A line whose channel field is
// a number and whose next fields are an identifier and Rx/Tx is a frame and must parse whole; a
// timestamped line that is not a frame is an event, ignored and counted (ignored_lines), as are
// header lines and comments. Any other line is an error.
//
// PEAK TRC: comment lines start with ';' (";$FILEVERSION=", ";$STARTTIME=" and ";$COLUMNS="
// are read). Versions 1.0 to 1.3 have fixed columns (1.0: N) O I L D; 1.1: N) O T I L D;
// 1.2: N) O B T I L D; 1.3: N) O B T I R L D), 2.0 and 2.1 the columns of ";$COLUMNS="
// (N number, O offset [ms], T type, B bus, I id, d Rx/Tx, R reserved, L DLC, l length, D data).
// Frames: 1.x types Rx/Tx (data "RTR": a remote frame; 1.0 "ERROR": an error frame) and Error;
// 2.x types DT, RR, FD, FB (BRS), FE (ESI), BI (BRS+ESI) and ER (error frame; with five data
// bytes the last two are the receive and transmit error counters). Warnings (id FFFFFFFF,
// 1.x "Warng") and 2.x ST/EC/EV are events, ignored and counted. An id of at most 4 hex digits is
// an 11-bit id, a longer one a 29-bit id (python-can writes 7 digits).
//
// Both: the channel or bus number n (1, 2, ...) becomes interface "can<n-1>" (python-can's
// channel numbering; "can0" when the file has no bus column). Times are absolute: the file's
// start time taken as UTC (neither format names a zone; 0 when the file has none) plus each
// frame's offset, exact to the nanosecond of the text. Hex digits may be upper or lower case.
// Lines may end in CR LF. Malformed lines throw CandumpError ("file:line: expected ... but
// found ...") or, with ReadOptions::skip_bad, are counted and skipped, as for candump logs. A
// NUL or other control byte (a binary file, not a text trace) is an error even with skip_bad.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>

#include "ilcan/drivers/candump_log.hpp"

namespace ilcan::drivers {

//! The trace formats read.
enum class TraceFormat : std::uint8_t { kCandump, kAsc, kTrc, kBlf };

//! "candump", "ASC", "TRC" or "BLF".
[[nodiscard]] std::string_view trace_format_name(TraceFormat f) noexcept;

//! The format of a file: by its name's extension (.asc, .trc, .blf, any case), else by its
//! first bytes `head` ("LOGG": BLF; '(' or DROPCOUNT: candump; ';': TRC;
//! date/base/Begin/internal/no internal/"//": ASC), else candump (whose reader then names what
//! is wrong).
[[nodiscard]] TraceFormat detect_trace_format(std::string_view path,
                                              std::string_view head) noexcept;

//! Parses a whole Vector ASC text. @throws CandumpError unless opts.skip_bad.
[[nodiscard]] CandumpLog parse_asc(std::string_view text, std::string_view name = "<memory>",
                                   ReadOptions opts = {});

//! Parses a whole PEAK TRC text. @throws CandumpError unless opts.skip_bad.
[[nodiscard]] CandumpLog parse_trc(std::string_view text, std::string_view name = "<memory>",
                                   ReadOptions opts = {});

//! Parses a whole Vector BLF file held in memory (blf_log.cpp has the layout): CAN, CAN FD and
//! error-frame objects in stored or zlib-compressed containers; other objects are counted in
//! ignored_lines. Errors are CandumpError "name:N: byte B: expected ... but found ...", N the
//! object's number. A malformed CAN object is skipped with ReadOptions::skip_bad; a broken
//! chain of objects (signature, size, zlib data that does not inflate to its size, an object
//! cut off at the end) is always an error: nothing after it can be trusted.
[[nodiscard]] CandumpLog parse_blf(std::string_view data, std::string_view name = "<memory>",
                                   ReadOptions opts = {});

//! Reads a candump, ASC, TRC or BLF file (detect_trace_format on its name and first bytes; a pipe
//! without a .asc/.trc name is read as candump), in chunks. Sets *format when given.
//! @throws std::runtime_error naming the path when it cannot be read, CandumpError on a
//! malformed line unless opts.skip_bad.
[[nodiscard]] CandumpLog read_trace_file(const std::string& path, ReadOptions opts = {},
                                         TraceFormat* format = nullptr);

//! Streams a candump, ASC, TRC or BLF file like read_trace_file, its entries handed to on_batch
//! in batches instead of kept (stream_candump_file); returns the log without its entries.
//! Candump logs stream in ≈ 256 KiB batches, ASC, TRC and BLF files in batches of 8192
//! entries, whatever their size.
//! @throws as read_trace_file, and what on_batch throws.
CandumpLog stream_trace_file(const std::string& path, const EntrySink& on_batch,
                             ReadOptions opts = {}, TraceFormat* format = nullptr);

}  // namespace ilcan::drivers
