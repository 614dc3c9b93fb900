// candump log reader/writer: golden lines from can-utils' own format and examples (lib.h,
// candump.c), the validation rules with their messages, files and pipes, the writer, and
// seeded property tests (random entries of every kind -> text -> entries; accepted text ->
// identical text, also after random mutations).
#include "ilcan/drivers/candump_log.hpp"

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <new>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <type_traits>
#include <vector>

#include "test_options.hpp"

// Counting operator new for the allocation-free checks. Weak: when another test of this
// binary brings its own replacement, that one wins and the check skips itself.
namespace {
thread_local bool g_count_allocs = false;
thread_local std::size_t g_allocs = 0;
}  // namespace

__attribute__((weak)) void* operator new(std::size_t n) {
  if (g_count_allocs) ++g_allocs;
  if (void* p = std::malloc(n != 0 ? n : 1)) return p;
  throw std::bad_alloc();
}
__attribute__((weak)) void operator delete(void* p) noexcept { std::free(p); }
__attribute__((weak)) void operator delete(void* p, std::size_t) noexcept { std::free(p); }

namespace ilcan::drivers {
namespace {

using Kind = LogEntry::Kind;

// ---------------------------------------------------------------------------------------------
// Helpers

CanFrame frame_of(std::string_view text) {
  CanFrame f;
  EXPECT_TRUE(parse_frame(text, f)) << text;
  return f;
}

std::string frame_text(const CanFrame& f) {
  std::array<char, 160> buf{};
  return {buf.data(), format_frame(f, buf.data())};
}

// The message of the CandumpError parsing `text` throws ("" when it parses).
std::string error_of(std::string_view text, std::string_view name = "t.log") {
  try {
    (void)parse_candump(text, name);
  } catch (const CandumpError& e) {
    return e.what();
  }
  return "";
}

// Text must parse to exactly one entry and re-emit identically.
LogEntry one_entry(const std::string& text) {
  const CandumpLog log = parse_candump(text);
  EXPECT_EQ(log.entries.size(), 1U) << text;
  EXPECT_EQ(format_candump(log), text);
  return log.entries.empty() ? LogEntry{} : log.entries.front();
}

std::string temp_path(const std::string& stem) {
  const char* dir = std::getenv("TMPDIR");
  return std::string(dir != nullptr ? dir : "/tmp") + "/ilcan_candump_" + stem + "_" +
         std::to_string(::getpid()) + ".log";
}

void write_file(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
  ASSERT_TRUE(out.good()) << path;
}

// ---------------------------------------------------------------------------------------------
// Random entries of every kind (the generator of the property tests)

struct Gen {
  std::mt19937_64 rng;
  explicit Gen(std::uint64_t seed) : rng(seed) {}

  std::uint64_t below(std::uint64_t n) {
    return std::uniform_int_distribution<std::uint64_t>(0, n - 1)(rng);
  }
  bool chance(double p) { return std::bernoulli_distribution(p)(rng); }

  CanFrame frame() {
    CanFrame f;
    const auto kind = below(6);
    const bool ext = chance(0.5);
    f.id = static_cast<std::uint32_t>(ext ? below(kExtendedIdMask + 1ULL)
                                          : below(kStandardIdMask + 1ULL));
    if (ext) f.flags = kExtended;
    std::size_t len = below(9);
    switch (kind) {
      case 0:
      case 1:  // classic data
        break;
      case 2:  // remote request
        f.flags = static_cast<std::uint8_t>(f.flags | kRemote);
        break;
      case 3:
      case 4: {  // CAN FD, any flag nibble (BRS, ESI, FDF and the reserved bit kept as read)
        static constexpr std::array<std::size_t, 16> kLens{0, 1,  2,  3,  4,  5,  6,  7,
                                                           8, 12, 16, 20, 24, 32, 48, 64};
        f.flags = static_cast<std::uint8_t>(f.flags | kFd);
        f.fd_flags = static_cast<std::uint8_t>(below(16));
        len = kLens[below(16)];
        break;
      }
      default:  // error frame: class bits in the id
        f.flags = kError;
        f.id = static_cast<std::uint32_t>(below(kExtendedIdMask + 1ULL));
        break;
    }
    f.len = static_cast<std::uint8_t>(len);
    if (!f.remote())
      for (std::size_t i = 0; i < len; ++i) f.data[i] = static_cast<std::uint8_t>(below(256));
    if (!f.fd() && len == 8 && chance(0.3)) f.len8_dlc = static_cast<std::uint8_t>(9 + below(7));
    return f;
  }

  static std::size_t digits(std::uint64_t v) {
    std::size_t n = 1;
    while (v >= 10) {
      v /= 10;
      ++n;
    }
    return n;
  }

  void timestamp(LogEntry& e) {
    switch (below(4)) {
      case 0:  // candump -t z (newer can-utils): seconds since start, %03lu
        e.sec = below(2000);
        break;
      case 1:  // far future, up to 20 digits
        e.sec = rng();
        break;
      default:  // now-ish
        e.sec = 1'600'000'000 + below(400'000'000);
        break;
    }
    e.sec_digits = static_cast<std::uint8_t>(std::max<std::size_t>(digits(e.sec), 1 + below(20)));
    e.frac_digits = chance(0.7) ? 6 : 9;
    e.nsec = static_cast<std::uint32_t>(below(1'000'000'000));
    if (e.frac_digits == 6) e.nsec -= e.nsec % 1000;
  }

  // A log of n entries over names drawn from a pool; DROPCOUNT timestamps as the reader sets
  // them (next frame's, else the previous one's); interfaces in order of first appearance.
  CandumpLog log(std::size_t n) {
    static const std::array<std::string, 9> kPool{"can0",
                                                  "can1",
                                                  "vcan10",
                                                  "canfd0",
                                                  "x",
                                                  "a23456789012345",    // 15: longest Linux name
                                                  "a234567890123456",   // 16
                                                  "a2345678901234567",  // 17: past the SIMD block
                                                  std::string(64, 'n')};
    CandumpLog log;
    std::vector<std::size_t> pool_to_iface(kPool.size(), SIZE_MAX);
    const std::size_t names = 1 + below(kPool.size());
    for (std::size_t k = 0; k < n; ++k) {
      const std::size_t pick = below(names);
      if (pool_to_iface[pick] == SIZE_MAX) {
        pool_to_iface[pick] = log.interfaces.size();
        log.interfaces.push_back(kPool[pick]);
      }
      LogEntry e;
      e.iface = static_cast<std::uint16_t>(pool_to_iface[pick]);
      if (chance(0.05)) {
        e = LogEntry::drop_entry(static_cast<std::uint32_t>(1 + below(0xFFFFFFFFULL)),
                                 static_cast<std::uint32_t>(below(0x100000000ULL)), e.iface);
      } else {
        e.frame = frame();
        timestamp(e);
        e.dir = static_cast<LogDirection>(below(3));
        const std::size_t name_len = kPool[pick].size();
        e.name_width = static_cast<std::uint8_t>(name_len + below(kMaxIfaceName - name_len + 1));
        log.iface_width = std::max<std::size_t>(log.iface_width, e.name_width);
      }
      log.entries.push_back(e);
    }
    std::vector<std::size_t> pending;  // DROPCOUNT lines: the next frame's time, or the last
    LogEntry last;
    for (std::size_t i = 0; i < log.entries.size(); ++i) {
      LogEntry& e = log.entries[i];
      if (e.kind == Kind::kDropCount) {
        pending.push_back(i);
        continue;
      }
      for (std::size_t k : pending) stamp(log.entries[k], e);
      pending.clear();
      last = e;
    }
    for (std::size_t k : pending) stamp(log.entries[k], last);
    return log;
  }

  static void stamp(LogEntry& e, const LogEntry& from) {
    e.sec = from.sec;
    e.nsec = from.nsec;
    e.frac_digits = from.frac_digits;
    e.sec_digits = from.sec_digits;
  }
};

// ---------------------------------------------------------------------------------------------
// Frames: the examples of can-utils lib.h (parse_canframe, snprintf_canframe) as golden values

TEST(CandumpFrame, CanUtilsExamplesParse) {
  CanFrame f = frame_of("123#");
  EXPECT_EQ(f.id, 0x123U);
  EXPECT_EQ(f.len, 0);
  EXPECT_EQ(f.flags, 0);

  f = frame_of("12345678#");
  EXPECT_EQ(f.id, 0x12345678U);
  EXPECT_TRUE(f.extended());
  EXPECT_EQ(f.len, 0);

  f = frame_of("123#R");
  EXPECT_TRUE(f.remote());
  EXPECT_EQ(f.len, 0);

  f = frame_of("123#R7");
  EXPECT_TRUE(f.remote());
  EXPECT_EQ(f.len, 7);

  f = frame_of("123#R8_9");
  EXPECT_TRUE(f.remote());
  EXPECT_EQ(f.len, 8);
  EXPECT_EQ(f.len8_dlc, 9);

  f = frame_of("123#00");
  EXPECT_EQ(f.len, 1);
  EXPECT_EQ(f.data[0], 0);

  f = frame_of("123#1122334455667788");
  EXPECT_EQ(f.len, 8);
  EXPECT_EQ(f.data[0], 0x11);
  EXPECT_EQ(f.data[7], 0x88);
  EXPECT_EQ(f.len8_dlc, 0);

  f = frame_of("123#1122334455667788_E");
  EXPECT_EQ(f.len, 8);
  EXPECT_EQ(f.len8_dlc, 14);

  f = frame_of("32345678#112233");  // error frame: CAN_ERR_FLAG 0x20000000 set
  EXPECT_TRUE(f.error());
  EXPECT_FALSE(f.extended());
  EXPECT_EQ(f.id, 0x12345678U);
  EXPECT_EQ(f.len, 3);

  f = frame_of("123##0112233");
  EXPECT_TRUE(f.fd());
  EXPECT_EQ(f.fd_flags, 0);
  EXPECT_EQ(f.len, 3);
  EXPECT_EQ(f.data[0], 0x11);

  EXPECT_EQ(frame_of("123##1112233").fd_flags, kBrs);
  EXPECT_EQ(frame_of("123##2112233").fd_flags, kEsi);
  f = frame_of("123##3");
  EXPECT_EQ(f.fd_flags, kBrs | kEsi);
  EXPECT_EQ(f.len, 0);

  f = frame_of("12345678#R5");
  EXPECT_TRUE(f.extended());
  EXPECT_TRUE(f.remote());
  EXPECT_EQ(f.len, 5);
}

TEST(CandumpFrame, CanUtilsExamplesFormatBack) {
  // snprintf_canframe's examples (sep = 0) and every accepted example above: text -> frame ->
  // the same text.
  for (const char* text :
       {"123#", "12345678#", "123#R", "123#R7", "123#R8_9", "123#00", "123#1122334455667788",
        "123#1122334455667788_E", "32345678#112233", "123##0112233", "123##1112233", "123##2112233",
        "123##3", "12345678#R5", "12345678#112233", "7FF#", "1FFFFFFF#",
        "3FFFFFFF#0000000000000000", "123##500112233445566778899AABBCCDDEEFF"}) {
    EXPECT_EQ(frame_text(frame_of(text)), text);
  }
}

TEST(CandumpFrame, FdFlagNibbleKeptAsRead) {
  // Debian's can-utils 2020.11 logs a received BRS frame as ##1; newer ones set FDF: ##5.
  const CanFrame old_style = frame_of("123##1AABB");
  const CanFrame new_style = frame_of("123##5AABB");
  EXPECT_EQ(old_style.fd_flags, kBrs);
  EXPECT_EQ(new_style.fd_flags, kBrs | kFdf);
  EXPECT_NE(old_style, new_style);
  EXPECT_EQ(frame_text(old_style), "123##1AABB");
  EXPECT_EQ(frame_text(new_style), "123##5AABB");
  for (unsigned nibble = 0; nibble < 16; ++nibble) {
    static constexpr char kHexDigits[] = "0123456789ABCDEF";
    const std::string text = std::string("1ABCDEF0##") + kHexDigits[nibble] + "00";
    EXPECT_EQ(frame_text(frame_of(text)), text);
  }
}

TEST(CandumpFrame, EveryFdLength) {
  for (std::size_t len = 0; len <= 64; ++len) {
    const std::string text = "123##1" + std::string(2 * len, 'A');
    CanFrame f;
    EXPECT_EQ(parse_frame(text, f), fd_len_valid(len)) << len;
    if (fd_len_valid(len)) {
      EXPECT_EQ(frame_text(f), text);
    }
  }
  CanFrame f;
  EXPECT_FALSE(parse_frame("123##1" + std::string(130, 'A'), f));  // 65 bytes
}

TEST(CandumpFrame, RejectsWhatCandumpNeverWrites) {
  // cansend and parse_canframe accept these; candump never writes them, so a log that has
  // them could not be reproduced byte for byte.
  CanFrame f;
  for (const char* text : {"123#R0",
                           "7A1#r",
                           "123#11.22.33.44.55.66.77.88",
                           "123#11.2233.44556677.88",
                           "45123#81:00:12345678#11223344.556677",
                           "123#deadbeef",
                           "abc#",
                           "123#R9",
                           "123#R8_8",
                           "123#R7_9",
                           "123#112233445566778899",
                           "123#1",
                           "123#112",
                           "123#11223344556677_9",
                           "123#1122334455667788_",
                           "123#1122334455667788_G",
                           "123#1122334455667788_9A",
                           "12#",
                           "1234#",
                           "123456789#",
                           "800#",
                           "40000000#",
                           "80000000#",
                           "C0000000#",
                           "23456789#R",
                           "2345678A##1",
                           "123##",
                           "123##G",
                           "123##1A",
                           "123##1112233445566778899",
                           "123##0_9",
                           "",
                           "#",
                           "123",
                           "123#\n",
                           "123# ",
                           "123#R "}) {
    EXPECT_FALSE(parse_frame(text, f)) << '"' << text << '"';
  }
}

TEST(CandumpFrame, FormatClampsLikeCanUtils) {
  CanFrame f;
  f.id = 0xFFFFFFFF;  // only the 11 id bits are written
  f.len = 200;        // classic: cut at 8 bytes
  EXPECT_EQ(frame_text(f), "7FF#0000000000000000");
  f.flags = kFd;
  f.fd_flags = 0xF5;  // the nibble only
  EXPECT_EQ(frame_text(f), "7FF##5" + std::string(128, '0'));
  f.flags = kError | kRemote | kFd;  // error frames are classic data frames
  f.len = 8;
  EXPECT_EQ(frame_text(f), "3FFFFFFF#0000000000000000");
  f.flags = kRemote;
  f.len = 3;
  EXPECT_EQ(frame_text(f), "7FF#R3");
  f.len8_dlc = 12;  // a raw DLC only with 8 bytes
  EXPECT_EQ(frame_text(f), "7FF#R3");
  f.len = 8;
  EXPECT_EQ(frame_text(f), "7FF#R8_C");
}

// ---------------------------------------------------------------------------------------------
// Lines

TEST(CandumpLine, Candump2020Format) {
  // candump.c: fprintf(logfile, "(%010lu.%06lu) %*s %s%s\n", sec, usec, width, name, frame, extra)
  LogEntry e = one_entry("(1600000000.000001) can0 123#DEADBEEF\n");
  EXPECT_EQ(e.kind, Kind::kFrame);
  EXPECT_EQ(e.sec, 1'600'000'000U);
  EXPECT_EQ(e.nsec, 1000U);
  EXPECT_EQ(e.frac_digits, 6);
  EXPECT_EQ(e.sec_digits, 10);
  EXPECT_EQ(e.dir, LogDirection::kNone);
  EXPECT_EQ(e.name_width, 4);
  EXPECT_EQ(e.frame, frame_of("123#DEADBEEF"));
  EXPECT_EQ(e.t_ns(), 1'600'000'000'000'001'000LL);

  e = one_entry("(1600000000.999999)  can0 12345678##5AABB R\n");
  EXPECT_EQ(e.dir, LogDirection::kRx);
  EXPECT_EQ(e.name_width, 5);
  EXPECT_EQ(e.nsec, 999'999'000U);
  EXPECT_EQ(one_entry("(1600000000.000000) vcan0 20000080#0000000000000000 T\n").dir,
            LogDirection::kTx);
}

TEST(CandumpLine, NineFractionalDigitsAndShortSeconds) {
  // Newer candump: -N gives "%010llu.%09llu"; -t z in log mode gives "%03llu".
  LogEntry e = one_entry("(1600000000.123456789) can0 123#\n");
  EXPECT_EQ(e.frac_digits, 9);
  EXPECT_EQ(e.nsec, 123'456'789U);
  e = one_entry("(000.000100) can0 123#\n");
  EXPECT_EQ(e.sec, 0U);
  EXPECT_EQ(e.sec_digits, 3);
  EXPECT_EQ(e.t_ns(), 100'000);
  e = one_entry("(7.000000) can0 123#\n");  // python-can's writer: "%f"
  EXPECT_EQ(e.sec_digits, 1);
  e = one_entry("(18446744073709551615.999999999) can0 123#\n");
  EXPECT_EQ(e.sec, 18446744073709551615ULL);
  EXPECT_EQ(e.t_ns(), INT64_MAX);  // saturates beyond 2262
  e = one_entry("(00000000000000000001.000000) can0 123#\n");
  EXPECT_EQ(e.sec, 1U);
  EXPECT_EQ(e.sec_digits, 20);
}

TEST(CandumpLine, TimeHelpers) {
  LogEntry e;
  e.set_t_ns(1'700'000'000'123'456'789LL);
  EXPECT_EQ(e.sec, 1'700'000'000U);
  EXPECT_EQ(e.nsec, 123'456'789U);
  EXPECT_EQ(e.t_ns(), 1'700'000'000'123'456'789LL);
  e.set_t_ns(-5);
  EXPECT_EQ(e.t_ns(), 0);
  e.sec = 9'223'372'036U;  // the last second before INT64_MAX [ns]
  e.nsec = 854'775'807U;
  EXPECT_EQ(e.t_ns(), INT64_MAX);
  e.nsec = 854'775'808U;
  EXPECT_EQ(e.t_ns(), INT64_MAX);

  const LogEntry f =
      LogEntry::frame_entry(frame_of("123#11"), 1'000'000'001'500LL, 2, LogDirection::kTx, 9);
  EXPECT_EQ(f.kind, Kind::kFrame);
  EXPECT_EQ(f.sec, 1000U);
  EXPECT_EQ(f.nsec, 1500U);
  EXPECT_EQ(f.iface, 2);
  EXPECT_EQ(f.frac_digits, 9);
  EXPECT_EQ(f.dir, LogDirection::kTx);
  const LogEntry d = LogEntry::drop_entry(3, 10, 1);
  EXPECT_EQ(d.kind, Kind::kDropCount);
  EXPECT_EQ(d.dropped, 3U);
  EXPECT_EQ(d.total_drops, 10U);
}

TEST(CandumpLine, WidthGrowsLikeCandumpAny) {
  // candump -l any: the width is the longest name seen so far (idx2dindex raises
  // max_devname_len when a new interface shows up), so early lines are padded less.
  const std::string text =
      "(1600000000.000001) can0 123#01\n"
      "(1600000000.000002) vcan10 124#02\n"
      "(1600000000.000003)   can0 125#03\n"
      "(1600000000.000004) vcan10 126#04\n";
  const CandumpLog log = parse_candump(text);
  ASSERT_EQ(log.interfaces, (std::vector<std::string>{"can0", "vcan10"}));
  EXPECT_EQ(log.iface_width, 6U);
  EXPECT_EQ(log.entries[0].name_width, 4);
  EXPECT_EQ(log.entries[2].name_width, 6);
  EXPECT_EQ(format_candump(log), text);
  EXPECT_EQ(log.iface_name(log.entries[1]), "vcan10");

  // Entries built in code (name_width 0) take the log's width.
  CandumpLog built;
  built.interfaces = {"can0", "vcan10"};
  built.iface_width = 6;
  built.entries.push_back(
      LogEntry::frame_entry(frame_of("123#01"), 1'600'000'000'000'001'000LL, 0));
  built.entries.push_back(
      LogEntry::frame_entry(frame_of("124#02"), 1'600'000'000'000'002'000LL, 1));
  EXPECT_EQ(format_candump(built),
            "(1600000000.000001)   can0 123#01\n(1600000000.000002) vcan10 124#02\n");
}

TEST(CandumpLine, DropCount) {
  // candump.c: "DROPCOUNT: dropped %u CAN frame%s on '%s' socket (total drops %u)\n"
  const std::string text =
      "(1600000000.000001) can0 123#01\n"
      "DROPCOUNT: dropped 1 CAN frame on 'can1' socket (total drops 1)\n"
      "DROPCOUNT: dropped 3 CAN frames on 'can0' socket (total drops 4)\n"
      "(1600000000.000005) can1 124#02\n"
      "DROPCOUNT: dropped 4294967295 CAN frames on 'can1' socket (total drops 0)\n";
  const CandumpLog log = parse_candump(text);
  ASSERT_EQ(log.entries.size(), 5U);
  EXPECT_EQ(log.interfaces, (std::vector<std::string>{"can0", "can1"}));
  const LogEntry& d1 = log.entries[1];
  EXPECT_EQ(d1.kind, Kind::kDropCount);
  EXPECT_EQ(d1.dropped, 1U);
  EXPECT_EQ(d1.total_drops, 1U);
  EXPECT_EQ(d1.iface, 1);
  EXPECT_EQ(log.entries[2].iface, 0);
  EXPECT_EQ(log.entries[2].dropped, 3U);
  // No timestamp of their own: the next frame's (the reception that reported the drop) ...
  EXPECT_EQ(d1.t_ns(), log.entries[3].t_ns());
  EXPECT_EQ(log.entries[2].t_ns(), log.entries[3].t_ns());
  // ... or, at the end, the previous frame's.
  EXPECT_EQ(log.entries[4].t_ns(), log.entries[3].t_ns());
  EXPECT_EQ(log.entries[4].dropped, 4294967295U);
  EXPECT_EQ(format_candump(log), text);

  const CandumpLog only =
      parse_candump("DROPCOUNT: dropped 2 CAN frames on 'x' socket (total drops 2)\n");
  ASSERT_EQ(only.entries.size(), 1U);
  EXPECT_EQ(only.entries[0].t_ns(), 0);
}

TEST(CandumpLine, IgnoredLinesAndLastNewline) {
  const std::string text =
      "# a comment\n"
      "\n"
      "   (1600000000.000001) can0 123#01\n"  // not starting with '(': canplayer skips it too
      "(1600000000.000002) can0 124#02\n"
      "(1600000000.000003) can0 125#03";  // no final newline: a trace cut short
  const CandumpLog log = parse_candump(text);
  EXPECT_EQ(log.ignored_lines, 3U);
  ASSERT_EQ(log.entries.size(), 2U);
  EXPECT_EQ(log.entries[1].frame.id, 0x125U);
  EXPECT_EQ(parse_candump("").entries.size(), 0U);
  EXPECT_EQ(parse_candump("\n\n\n").ignored_lines, 3U);
}

TEST(CandumpLine, MessagesSayWhereAndWhat) {
  EXPECT_EQ(error_of("(1600000000.000001) can0 123#01\n(1600000000.000001 can0 123#\n"),
            "t.log:2: expected ')' after the fractional seconds but found ' can0 123#'");
  EXPECT_EQ(error_of("(1600000000.000001) can0 1234#01\n"),
            "t.log:1: expected 3 or 8 hex digits of CAN id and '#' but found '1234#01'");
  EXPECT_EQ(
      error_of("(1600000000.00001) can0 123#\n"),
      "t.log:1: expected exactly 6 or 9 fractional digits of seconds but found '00001) can0 123#'");
  EXPECT_EQ(error_of("(1600000000.000001) can0 123#112233445566778899\n"),
            "t.log:1: expected at most 8 data bytes in a classic frame (16 hex digits) but found "
            "'112233445566778899'");
  EXPECT_EQ(error_of("(1600000000.000001) can0 123##1112233445566778899\n"),
            "t.log:1: expected a CAN FD length (0..8, 12, 16, 20, 24, 32, 48 or 64 bytes) but "
            "found '112233445566778899'");
  EXPECT_EQ(error_of("(1600000000.000001) can0 123#deadbeef\n"),
            "t.log:1: expected upper-case hex data, then end of line or ' R'/' T' but found "
            "'deadbeef' (candump writes upper case)");
  EXPECT_EQ(error_of("(1600000000.000001) can0 123#DEADBEEF\r\n"),
            "t.log:1: expected upper-case hex data, then end of line or ' R'/' T' but found '\\r'");
  EXPECT_EQ(error_of("(1600000000.000001) can0\n"),
            "t.log:1: expected ' ' and a CAN frame after the interface name but found end of line");
  EXPECT_EQ(error_of("(1600000000.000001) can0 123#R0\n"),
            "t.log:1: expected a remote length 1..8 or nothing (candump writes no 'R0') but "
            "found '0'");
  EXPECT_EQ(error_of("(1600000000.000001) can0 123#1122334455667788_8\n"),
            "t.log:1: expected a raw DLC 9..F after '_' but found '_8'");
  EXPECT_EQ(error_of("(1600000000.000001) can0 123#11_9\n"),
            "t.log:1: expected '_<raw DLC>' only after 8 data bytes but found '_9'");
  EXPECT_EQ(error_of("(1600000000.000001) can0 C0000000#\n"),
            "t.log:1: expected an 8-digit CAN id below 40000000 (29-bit id, or error frame) but "
            "found 'C0000000#'");
  EXPECT_EQ(error_of("DROPCOUNT: dropped 2 CAN frame on 'can0' socket (total drops 2)\n"),
            "t.log:1: expected 'frames' for more than one dropped frame but found ' on 'can0' "
            "socket (total...'");
  EXPECT_EQ(error_of("DROPCOUNT: dropped 1 CAN frames on 'can0' socket (total drops 2)\n"),
            "t.log:1: expected 'frame' (no 's') for one dropped frame but found 'frames on 'can0' "
            "socket ...'");
  EXPECT_EQ(
      error_of("(1600000000.000001) can0 123#\x01\n"),
      "t.log:1: expected upper-case hex data, then end of line or ' R'/' T' but found '\\x01'");
  try {
    (void)parse_candump("\n\n(1.000000) c 123#R0\n", "trace_3.log");
    FAIL() << "no error";
  } catch (const CandumpError& e) {
    EXPECT_EQ(e.file(), "trace_3.log");
    EXPECT_EQ(e.line(), 3U);
  }
}

TEST(CandumpLine, ValidationRules) {
  const std::string ok = "(1600000000.000001) can0 ";
  for (const char* bad : {
           "(1600000000.0000011) can0 123#\n",   // 7 fractional digits
           "(1600000000.00000001) can0 123#\n",  // 8
           "(1600000000) can0 123#\n",           // no fraction
           "(1600000000.) can0 123#\n",
           "(.000001) can0 123#\n",
           "(1600000000,000001) can0 123#\n",
           "(1600000000.000001)can0 123#\n",
           "(1600000000.000001) can0  123#\n",  // two blanks after the name
           "(1600000000.000001) can0\t123#\n",
           "(1600000000.000001)  123#\n",                 // no name: the frame would be the name
           "(123456789012345678901.000001) can0 123#\n",  // 21 digits of seconds
           "(18446744073709551616.000000) can0 123#\n",   // 2^64
           "(1600000000.000001) can0 123#01 X\n",
           "(1600000000.000001) can0 123#01 R \n",
           "(1600000000.000001) can0 123#01 RT\n",
           "(1600000000.000001) can0 123#01  R\n",
           "(1600000000.000001) can0 123#01 r\n",
           "DROPCOUNT: dropped 0 CAN frame on 'can0' socket (total drops 0)\n",
           "DROPCOUNT: dropped 01 CAN frame on 'can0' socket (total drops 1)\n",
           "DROPCOUNT: dropped 4294967296 CAN frames on 'can0' socket (total drops 1)\n",
           "DROPCOUNT: dropped -1 CAN frames on 'can0' socket (total drops 1)\n",
           "DROPCOUNT: dropped 1 CAN frame on '' socket (total drops 1)\n",
           "DROPCOUNT: dropped 1 CAN frame on 'can0' socket (total drops 1) \n",
           "DROPCOUNT: dropped 1 CAN frame on 'can0' socket (total drops 01)\n",
           "DROPCOUNT: dropped 1 CAN frame on can0 socket (total drops 1)\n",
           "DROPCOUNT:\n",
       }) {
    EXPECT_NE(error_of(bad), "") << bad;
  }
  // A name of 64 bytes, or padded to 64 columns, is the limit.
  EXPECT_EQ(error_of(ok.substr(0, 20) + std::string(64, 'n') + " 123#\n"), "");
  EXPECT_EQ(error_of(ok.substr(0, 20) + std::string(60, ' ') + "can0 123#\n"), "");
  EXPECT_NE(error_of(ok.substr(0, 20) + std::string(65, 'n') + " 123#\n"), "");
  EXPECT_NE(error_of(ok.substr(0, 20) + std::string(61, ' ') + "can0 123#\n"), "");
  // Names are any bytes but blanks and control characters.
  EXPECT_EQ(error_of(ok.substr(0, 20) + "c\xC3\xA4n#0 123#\n"), "");
}

TEST(CandumpLine, SkipBadCountsAndKeepsTheRest) {
  std::string text;
  for (int i = 0; i < 20; ++i) {
    text += "(1600000000.000001) can0 123#01\n";
    text += "(1600000000.000001) can0 123#0\n";  // odd number of digits
  }
  text += "# comment\n";
  ReadOptions opts;
  opts.skip_bad = true;
  opts.max_bad_messages = 3;
  const CandumpLog log = parse_candump(text, "bad.log", opts);
  EXPECT_EQ(log.entries.size(), 20U);
  EXPECT_EQ(log.bad_lines, 20U);
  EXPECT_EQ(log.ignored_lines, 1U);
  ASSERT_EQ(log.bad_line_messages.size(), 3U);
  EXPECT_EQ(log.bad_line_messages[0],
            "bad.log:2: expected an even number of hex digits of data but found '0'");
  EXPECT_EQ(log.bad_line_messages[2].rfind("bad.log:6: ", 0), 0U);
  // A malformed line adds no interface.
  EXPECT_TRUE(parse_candump("(1600000000.000001) can9 123#0\n", "x", opts).interfaces.empty());
}

TEST(CandumpLine, LongLinesAreSkippedWhole) {
  ReadOptions opts;
  opts.skip_bad = true;
  const std::string junk(5000, 'x');
  const std::string text = "(1600000000.000001) can0 123#01\n(" + junk + "\n# " + junk +
                           "\n(1600000000.000002) can0 124#02\n";
  const CandumpLog log = parse_candump(text, "long.log", opts);
  EXPECT_EQ(log.entries.size(), 2U);
  EXPECT_EQ(log.bad_lines, 1U);
  EXPECT_EQ(log.ignored_lines, 1U);
  ASSERT_EQ(log.bad_line_messages.size(), 1U);
  EXPECT_EQ(log.bad_line_messages[0],
            "long.log:2: expected 1..20 decimal digits of seconds after '(' but found "
            "'xxxxxxxxxxxxxxxxxxxxxxxx...'");
}

// ---------------------------------------------------------------------------------------------
// Files, pipes and the writer

TEST(CandumpFile, ReadsAcrossChunksLikeParse) {
  // Long ignored and bad lines that span the reader's 256 KiB chunks, and ~1.3 MiB of lines
  // after them, shifted by 0..63 bytes, so that chunk ends fall into every part of a line.
  Gen gen(ilcan::test::seed());
  const CandumpLog log = gen.log(15'000);
  const std::string lines = format_candump(log);
  const std::string head =
      "# " + std::string((1 << 20) + 100, 'c') + "\n(" + std::string(1 << 20, '9') + "\n";
  const std::string path = temp_path("chunks");
  ReadOptions opts;
  opts.skip_bad = true;
  for (std::size_t shift = 0; shift < 64; ++shift) {
    SCOPED_TRACE("shift " + std::to_string(shift));
    const std::string text = head + "#" + std::string(shift, 's') + "\n" + lines;
    write_file(path, text);
    const CandumpLog from_file = read_candump_file(path, opts);
    EXPECT_EQ(from_file.bad_lines, 1U);
    EXPECT_EQ(from_file.ignored_lines, 2U);
    EXPECT_EQ(from_file.interfaces, log.interfaces);
    EXPECT_EQ(from_file.iface_width, log.iface_width);
    ASSERT_EQ(from_file.entries.size(), log.entries.size());
    ASSERT_TRUE(from_file.entries == log.entries);
    if (shift == 0) {
      const CandumpLog from_memory = parse_candump(text, path, opts);
      EXPECT_EQ(from_file.bad_line_messages, from_memory.bad_line_messages);
      EXPECT_TRUE(from_memory.entries == log.entries);
    }
  }
  std::remove(path.c_str());
}

TEST(CandumpFile, ErrorsNameTheFile) {
  const std::string path = temp_path("errors");
  write_file(path, "(1600000000.000001) can0 123#01\n(1600000000.000001) can0 123\n");
  try {
    (void)read_candump_file(path);
    FAIL() << "no error";
  } catch (const CandumpError& e) {
    EXPECT_EQ(e.file(), path);
    EXPECT_EQ(e.line(), 2U);
    EXPECT_EQ(std::string(e.what()).rfind(path + ":2: expected ", 0), 0U) << e.what();
  }
  std::remove(path.c_str());
  try {
    (void)read_candump_file("/nonexistent/dir/trace.log");
    FAIL() << "no error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("'/nonexistent/dir/trace.log'"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("No such file"), std::string::npos) << e.what();
  }
  EXPECT_EQ(read_candump_file("/dev/null").entries.size(), 0U);
}

// Issue 15, item 9: a 2 GB sparse file was read as a log of 0 frames (exit 0), and /dev/zero
// with --skip-bad was read forever. Binary data where a line starts is a bad line, and a line
// without an end after 16 MiB stops the read even with skip_bad.
TEST(CandumpFile, BinaryDataAndEndlessLinesAreErrors) {
  const std::string path = temp_path("sparse");
  write_file(path, "");
  std::filesystem::resize_file(path, std::uintmax_t{2} << 30);  // 2 GiB of holes: NUL bytes
  try {
    (void)read_candump_file(path);
    FAIL() << "a sparse file read as a log";
  } catch (const CandumpError& e) {
    EXPECT_EQ(e.line(), 1U);
    EXPECT_NE(std::string(e.what()).find("not binary data but found '\\x00\\x00"),
              std::string::npos)
        << e.what();
  }
  std::remove(path.c_str());
  ReadOptions skip;
  skip.skip_bad = true;
  for (const char* dev : {"/dev/zero", path.c_str()}) {
    if (dev == path) write_file(path, "(1600000000.000001) can0 123#01\n" + std::string(17 << 20, 'x'));
    try {
      (void)read_candump_file(dev, skip);
      FAIL() << dev << ": read to its end";
    } catch (const CandumpError& e) {
      EXPECT_NE(std::string(e.what()).find("a line longer than 16 MiB without a line end: not a "
                                           "candump log"),
                std::string::npos)
          << e.what();
    }
  }
  std::remove(path.c_str());
  // A stray binary byte inside a log is one bad line that --skip-bad can skip.
  const CandumpLog log = parse_candump(
      "(1600000000.000001) can0 123#01\n\x01garbage\n(1600000000.000002) can0 124#02\n", "x.log",
      skip);
  EXPECT_EQ(log.entries.size(), 2U);
  EXPECT_EQ(log.bad_lines, 1U);
}

TEST(CandumpFile, ReadsAPipe) {
  // `candump -L vcan0 | ...` or a FIFO: not mappable, read as a stream.
  const std::string path = temp_path("fifo");
  ::unlink(path.c_str());
  ASSERT_EQ(::mkfifo(path.c_str(), 0600), 0);
  Gen gen(ilcan::test::seed() + 1);
  const CandumpLog log = gen.log(20'000);
  const std::string text = format_candump(log);
  std::thread writer([&] {
    std::ofstream out(path, std::ios::binary);
    out << text;
  });
  const CandumpLog read = read_candump_file(path);
  writer.join();
  ::unlink(path.c_str());
  EXPECT_TRUE(read.entries == log.entries);
  EXPECT_EQ(format_candump(read), text);
}

TEST(CandumpWriter, WritesWhatTheReaderReads) {
  Gen gen(ilcan::test::seed() + 2);
  CandumpLog log = gen.log(5000);
  const std::string path = temp_path("writer");
  {
    CandumpWriter w(path, log.iface_width);
    for (const LogEntry& e : log.entries) w.write(e, log.iface_name(e));
    w.close();
    w.close();  // idempotent
    EXPECT_THROW(w.write(log.entries[0], "can0"), std::runtime_error);
  }
  const CandumpLog read = read_candump_file(path);
  std::remove(path.c_str());
  EXPECT_TRUE(read.entries == log.entries);
  EXPECT_EQ(read.interfaces, log.interfaces);

  {  // padded to the writer's width when the entries carry none
    CandumpWriter w(path, 6);
    w.write(LogEntry::frame_entry(frame_of("123#01"), 1'000'000'000'000'000'000LL), "can0");
    w.write(LogEntry::drop_entry(2, 7), "can0");
    EXPECT_THROW(w.write(LogEntry{}, std::string(65, 'n')), std::invalid_argument);
  }
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  std::remove(path.c_str());
  EXPECT_EQ(ss.str(),
            "(1000000000.000000)   can0 123#01\n"
            "DROPCOUNT: dropped 2 CAN frames on 'can0' socket (total drops 7)\n");

  EXPECT_THROW(CandumpWriter("/nonexistent/dir/x.log"), std::runtime_error);
}

TEST(CandumpWriter, FormatCandumpChecksItsInput) {
  CandumpLog log;
  log.entries.push_back(LogEntry{});
  EXPECT_THROW((void)format_candump(log), std::out_of_range);
  log.interfaces = {std::string(65, 'n')};
  EXPECT_THROW((void)format_candump(log), std::invalid_argument);
  log.interfaces = {"can0"};
  log.iface_width = 65;
  EXPECT_THROW((void)format_candump(log), std::invalid_argument);
}

TEST(CandumpFormat, LongestLineFitsKMaxLogLine) {
  LogEntry e;
  e.sec = UINT64_MAX;
  e.sec_digits = 20;
  e.frac_digits = 9;
  e.dir = LogDirection::kTx;
  e.frame.flags = kExtended | kFd;
  e.frame.id = kExtendedIdMask;
  e.frame.len = 64;
  const std::string name(kMaxIfaceName, 'n');
  std::array<char, kMaxLogLine + 64> buf{};
  buf.fill('\x7F');
  const std::size_t n = format_entry(e, name, kMaxIfaceName, buf.data());
  EXPECT_LE(n, kMaxLogLine);
  EXPECT_EQ(buf[n - 1], '\n');
  for (std::size_t i = n; i < buf.size(); ++i) ASSERT_EQ(buf[i], '\x7F') << i;
  e = LogEntry::drop_entry(UINT32_MAX, UINT32_MAX);
  EXPECT_LE(format_entry(e, name, kMaxIfaceName, buf.data()), kMaxLogLine);
  EXPECT_EQ(format_entry(e, std::string(65, 'n'), 0, buf.data()), 0U);
  e.kind = Kind::kFrame;
  EXPECT_EQ(format_entry(e, "can0", 65, buf.data()), 0U);
  static_assert(noexcept(format_entry(e, name, 0, buf.data())));
  static_assert(noexcept(format_frame(e.frame, buf.data())));
  static_assert(std::is_trivially_copyable_v<LogEntry>);
}

TEST(CandumpFormat, AllocationFree) {
  g_allocs = 0;
  g_count_allocs = true;
  {
    auto* probe = new std::array<char, 100>();
    asm volatile("" : : "g"(probe) : "memory");
    delete probe;
  }
  g_count_allocs = false;
  if (g_allocs == 0) GTEST_SKIP() << "operator new here is not the counting one";

  Gen gen(ilcan::test::seed() + 3);
  const CandumpLog log = gen.log(2000);
  std::array<char, kMaxLogLine> buf{};
  std::size_t bytes = 0;
  CanFrame f;
  g_allocs = 0;
  g_count_allocs = true;
  for (const LogEntry& e : log.entries) {
    bytes += format_entry(e, log.interfaces[e.iface], log.iface_width, buf.data());
    bytes += format_frame(e.frame, buf.data());
    bytes += parse_frame("123#1122334455667788", f) ? 1U : 0U;
  }
  g_count_allocs = false;
  EXPECT_EQ(g_allocs, 0U);
  EXPECT_GT(bytes, 0U);
}

// ---------------------------------------------------------------------------------------------
// Seeded properties (--seed=N --count=N)

TEST(CandumpProperty, EntriesToTextToEntries) {
  Gen gen(ilcan::test::seed());
  const std::uint64_t rounds = std::max<std::uint64_t>(1, ilcan::test::count() / 100);
  for (std::uint64_t r = 0; r < rounds; ++r) {
    const CandumpLog log = gen.log(1 + gen.below(300));
    const std::string text = format_candump(log);
    const CandumpLog back = parse_candump(text);
    ASSERT_EQ(back.interfaces, log.interfaces) << "seed " << ilcan::test::seed() << " round " << r;
    ASSERT_EQ(back.iface_width, log.iface_width);
    ASSERT_EQ(back.entries.size(), log.entries.size());
    for (std::size_t i = 0; i < log.entries.size(); ++i) {
      if (back.entries[i] == log.entries[i]) continue;
      std::array<char, kMaxLogLine> line{};
      const LogEntry& e = log.entries[i];
      FAIL() << "seed " << ilcan::test::seed() << " round " << r << " entry " << i << ": "
             << std::string(line.data(),
                            format_entry(e, log.interfaces[e.iface], e.name_width, line.data()));
    }
    ASSERT_EQ(format_candump(back), text);  // parse -> format: identical bytes
  }
}

TEST(CandumpProperty, EveryFrameKindRoundTrips) {
  Gen gen(ilcan::test::seed() + 10);
  std::array<char, 160> buf{};
  for (std::uint64_t i = 0; i < ilcan::test::count() * 10; ++i) {
    const CanFrame f = gen.frame();
    const std::size_t n = format_frame(f, buf.data());
    CanFrame back;
    ASSERT_TRUE(parse_frame({buf.data(), n}, back)) << std::string(buf.data(), n);
    ASSERT_EQ(back, f) << std::string(buf.data(), n);
  }
}

// One random byte edit of a valid line: whatever the reader accepts, it must re-emit exactly
// (it accepts nothing looser than candump's own output), and it must never crash.
TEST(CandumpProperty, MutatedLinesAreRejectedOrReproduced) {
  Gen gen(ilcan::test::seed() + 20);
  static constexpr std::string_view kAlphabet =
      "0123456789ABCDEFabcdefRrTt#_.() '\n\r\tDSx\x7F\x80\xFF";
  ReadOptions opts;
  opts.skip_bad = true;
  std::size_t accepted = 0;
  for (std::uint64_t i = 0; i < ilcan::test::count() * 10; ++i) {
    const CandumpLog one = gen.log(1);
    std::string line = format_candump(one);
    const std::size_t at = gen.below(line.size());
    switch (gen.below(3)) {
      case 0:
        line[at] = kAlphabet[gen.below(kAlphabet.size())];
        break;
      case 1:
        line.erase(at, 1);
        break;
      default:
        line.insert(at, 1, kAlphabet[gen.below(kAlphabet.size())]);
        break;
    }
    const CandumpLog log = parse_candump(line, "mutated", opts);
    if (log.bad_lines != 0 || log.entries.empty()) continue;
    ++accepted;
    // Accepted: the text is canonical, bar ignored lines and a missing final newline.
    std::string expected;
    std::istringstream lines(line);
    for (std::string l; std::getline(lines, l);)
      if (!l.empty() && (l[0] == '(' || l.rfind("DROPCOUNT", 0) == 0)) expected += l + "\n";
    ASSERT_EQ(format_candump(log), expected) << "seed " << ilcan::test::seed() << " i " << i;
  }
  EXPECT_GT(accepted, 0U);
}

// ---------------------------------------------------------------------------------------------
// Cross-checks with the real can-utils (Debian's 2020.11 binaries): log2long and log2asc decode
// each line with can-utils' own parse_canframe() and need no CAN socket (this kernel has no
// SocketCAN; canplayer and candump need one and are left to the vcan tests in a VM).

bool have_tool(const char* path) { return ::access(path, X_OK) == 0; }

std::string run(const std::string& cmd) {
  std::string out;
  std::FILE* p = ::popen(cmd.c_str(), "r");
  if (p == nullptr) return out;
  std::array<char, 1 << 16> buf{};
  for (std::size_t n; (n = std::fread(buf.data(), 1, buf.size(), p)) > 0;)
    out.append(buf.data(), n);
  const int rc = ::pclose(p);
  EXPECT_EQ(rc, 0) << cmd;
  return out;
}

std::vector<std::string> tokens(const std::string& line) {
  std::vector<std::string> t;
  std::istringstream in(line);
  for (std::string w; in >> w;) t.push_back(w);
  return t;
}

std::vector<std::string> lines_of(const std::string& text) {
  std::vector<std::string> v;
  std::istringstream in(text);
  for (std::string l; std::getline(in, l);) v.push_back(l);
  return v;
}

std::uint32_t hex_value(const std::string& s) {
  return static_cast<std::uint32_t>(std::stoul(s, nullptr, 16));
}

// Frame lines of a log as text tokens (timestamp, name, frame[, R|T]).
std::vector<std::vector<std::string>> frame_line_tokens(const std::string& text) {
  std::vector<std::vector<std::string>> v;
  for (const std::string& l : lines_of(text))
    if (!l.empty() && l[0] == '(') v.push_back(tokens(l));
  return v;
}

// log2long prints "%s  %s  %s": the timestamp and name as read, then sprint_long_canframe()
// (id right-aligned in 8 columns, "[len]", data bytes or "remote request", ASCII).
void expect_log2long_agrees(const CandumpLog& log, const std::string& path,
                            const std::string& what) {
  std::string frames_only;  // log2long stops at the first line it cannot parse: no DROPCOUNT
  const std::string text = format_candump(log);
  for (const std::string& l : lines_of(text))
    if (l[0] == '(') frames_only += l + "\n";
  write_file(path, frames_only);
  const std::vector<std::string> out = lines_of(run("log2long < '" + path + "'"));
  std::remove(path.c_str());
  const auto ours = frame_line_tokens(text);
  std::vector<const LogEntry*> frames;
  for (const LogEntry& e : log.entries)
    if (e.kind == Kind::kFrame) frames.push_back(&e);
  ASSERT_EQ(out.size(), frames.size()) << what;
  for (std::size_t i = 0; i < frames.size(); ++i) {
    const CanFrame& f = frames[i]->frame;
    const std::vector<std::string> t = tokens(out[i]);
    SCOPED_TRACE(what + ", line " + std::to_string(i + 1) + ": " + out[i]);
    ASSERT_GE(t.size(), 4U);
    EXPECT_EQ(t[0], ours[i][0]);  // timestamp text
    EXPECT_EQ(t[1], log.interfaces[frames[i]->iface]);
    const bool eight = f.extended() || f.error();  // 8 hex digits
    EXPECT_EQ(t[2].size(), eight ? 8U : 3U);
    EXPECT_EQ(hex_value(t[2]), f.error() ? (f.id | 0x20000000U) : f.id);
    const std::string len =
        f.fd() ? "[" + std::string(f.len < 10 ? "0" : "") + std::to_string(f.len) + "]"
               : "[" + std::to_string(f.len) + "]";
    EXPECT_EQ(t[3], len);
    if (f.remote()) {
      ASSERT_EQ(t.size(), 6U);
      EXPECT_EQ(t[4] + " " + t[5], "remote request");
      continue;
    }
    ASSERT_GE(t.size(), 4U + f.len);
    for (std::size_t k = 0; k < f.len; ++k) EXPECT_EQ(hex_value(t[4 + k]), f.data[k]) << k;
  }
}

// A log with increasing 6-digit timestamps from 1600000000 s: what log2asc can take.
CandumpLog log2asc_friendly(Gen& gen, std::size_t n) {
  CandumpLog log = gen.log(n);
  std::uint64_t t_us = 1'600'000'000'000'000ULL;
  for (LogEntry& e : log.entries) {
    t_us += gen.below(5000);
    e.sec = t_us / 1'000'000;
    e.nsec = static_cast<std::uint32_t>(t_us % 1'000'000) * 1000U;
    e.frac_digits = 6;
    e.sec_digits = 10;
  }
  return log;
}

TEST(CandumpCanUtils, Log2longDecodesGoldenLinesLikeUs) {
  if (!have_tool("/usr/bin/log2long")) GTEST_SKIP() << "can-utils' log2long not installed";
  // lib.h's examples that candump can write, as log lines.
  std::string text;
  for (const char* frame :
       {"123#", "12345678#", "123#R", "123#R7", "123#R8_9", "123#00", "123#1122334455667788",
        "123#1122334455667788_E", "32345678#112233", "123##0112233", "123##1112233", "123##2112233",
        "123##3", "12345678#R5", "12345678##500112233445566778899AABB"})
    text += std::string("(1600000000.000001) can0 ") + frame + "\n";
  const CandumpLog log = parse_candump(text);
  ASSERT_EQ(format_candump(log), text);
  expect_log2long_agrees(log, temp_path("golden"), "golden");
}

TEST(CandumpCanUtils, Log2longDecodesRandomLogsLikeUs) {
  if (!have_tool("/usr/bin/log2long")) GTEST_SKIP() << "can-utils' log2long not installed";
  Gen gen(ilcan::test::seed() + 30);
  const std::uint64_t rounds = std::max<std::uint64_t>(1, ilcan::test::count() / 250);
  for (std::uint64_t r = 0; r < rounds; ++r) {
    const CandumpLog log = parse_candump(format_candump(gen.log(500)));
    expect_log2long_agrees(
        log, temp_path("log2long"),
        "seed " + std::to_string(ilcan::test::seed()) + " round " + std::to_string(r));
  }
}

TEST(CandumpCanUtils, Log2ascAgreesOnFlagsDirectionAndTime) {
  if (!have_tool("/usr/bin/log2asc")) GTEST_SKIP() << "can-utils' log2asc not installed";
  // log2asc -f writes every frame in its CANFD form: channel, Rx/Tx (from the ' R'/' T' that
  // can-utils' own reader splits off), id with 'x' for 29 bit, BRS, ESI, DLC, length, data,
  // flags (RTR 0x10, FDF 0x1000, BRS 0x2000, ESI 0x4000), time since the first line.
  Gen gen(ilcan::test::seed() + 40);
  const CandumpLog log = parse_candump(format_candump(log2asc_friendly(gen, 3000)));
  const std::string path = temp_path("log2asc");
  write_file(path, format_candump(log));
  std::string cmd = "log2asc -f -I '" + path + "'";
  for (const std::string& name : log.interfaces) cmd += " '" + name + "'";
  std::vector<std::string> out = lines_of(run(cmd));
  std::remove(path.c_str());
  ASSERT_GE(out.size(), 3U);
  EXPECT_EQ(out[1], "base hex  timestamps absolute");
  out.erase(out.begin(), out.begin() + 3);  // banner
  std::vector<const LogEntry*> frames;
  for (const LogEntry& e : log.entries)
    if (e.kind == Kind::kFrame) frames.push_back(&e);
  ASSERT_EQ(out.size(), frames.size());
  const std::int64_t t0_us = frames.front()->t_ns() / 1000;
  for (std::size_t i = 0; i < frames.size(); ++i) {
    const LogEntry& e = *frames[i];
    const CanFrame& f = e.frame;
    const std::vector<std::string> t = tokens(out[i]);
    SCOPED_TRACE("line " + std::to_string(i + 1) + ": " + out[i]);
    ASSERT_EQ(t.size(), 9U + (f.remote() ? 0U : f.len) + 8U);
    const std::int64_t dt_us = e.t_ns() / 1000 - t0_us;
    char time[32];
    std::snprintf(time, sizeof time, "%lld.%06lld", static_cast<long long>(dt_us / 1'000'000),
                  static_cast<long long>(dt_us % 1'000'000));
    EXPECT_EQ(t[0], time);
    EXPECT_EQ(t[1], "CANFD");
    EXPECT_EQ(std::stoul(t[2]), e.iface + 1U);
    EXPECT_EQ(t[3], e.dir == LogDirection::kTx ? "Tx" : "Rx");
    EXPECT_EQ(t[4].back() == 'x', f.extended());
    EXPECT_EQ(hex_value(t[4]), f.id);
    const bool fd = f.fd();
    EXPECT_EQ(t[5], fd && (f.fd_flags & kBrs) != 0 ? "1" : "0");
    EXPECT_EQ(t[6], fd && (f.fd_flags & kEsi) != 0 ? "1" : "0");
    EXPECT_EQ(hex_value(t[7]), fd_len_to_dlc(f.len));
    EXPECT_EQ(std::stoul(t[8]), f.remote() ? 0U : f.len);
    const std::size_t data_end = 9 + (f.remote() ? 0U : f.len);
    for (std::size_t k = 9; k < data_end; ++k) EXPECT_EQ(hex_value(t[k]), f.data[k - 9]);
    std::uint32_t flags = f.remote() ? 0x10U : 0U;
    if (fd) {
      flags = 0x1000U | ((f.fd_flags & kBrs) != 0 ? 0x2000U : 0U) |
              ((f.fd_flags & kEsi) != 0 ? 0x4000U : 0U);
    }
    EXPECT_EQ(hex_value(t[data_end + 2]), flags);
  }
}

TEST(CandumpCanUtils, WeRejectSomeLinesCanUtilsAccepts) {
  // Deliberate: cansend-style spellings that candump never writes could not be re-emitted
  // byte for byte, so the reader refuses them (can-utils' parse_canframe takes them).
  if (!have_tool("/usr/bin/log2long")) GTEST_SKIP() << "can-utils' log2long not installed";
  for (const char* frame : {"123#R0", "7A1#r", "123#11.22.33", "1a3#deadbeef", "123##1aa"}) {
    const std::string line = std::string("(1600000000.000001) can0 ") + frame + "\n";
    const std::string path = temp_path("deviation");
    write_file(path, line);
    EXPECT_EQ(run("log2long < '" + path + "'").empty(), false) << frame;
    std::remove(path.c_str());
    EXPECT_NE(error_of(line), "") << frame;
  }
}

TEST(CandumpCanUtils, MutatedLinesWeAcceptCanUtilsDecodesTheSame) {
  // Differential: random one-byte edits of valid lines; every line our reader accepts,
  // can-utils must decode to the same frame.
  if (!have_tool("/usr/bin/log2long")) GTEST_SKIP() << "can-utils' log2long not installed";
  Gen gen(ilcan::test::seed() + 50);
  static constexpr std::string_view kAlphabet = "0123456789ABCDEF#_R ";
  CandumpLog accepted;
  ReadOptions opts;
  opts.skip_bad = true;
  for (std::uint64_t i = 0; i < ilcan::test::count() * 5; ++i) {
    const CandumpLog one = gen.log(1);
    if (one.entries[0].kind != Kind::kFrame) continue;
    std::string line = format_candump(one);
    const std::size_t at = gen.below(line.size() - 1);
    switch (gen.below(3)) {
      case 0:
        line[at] = kAlphabet[gen.below(kAlphabet.size())];
        break;
      case 1:
        line.erase(at, 1);
        break;
      default:
        line.insert(at, 1, kAlphabet[gen.below(kAlphabet.size())]);
        break;
    }
    const CandumpLog log = parse_candump(line, "m", opts);
    if (log.entries.size() != 1 || log.entries[0].kind != Kind::kFrame) continue;
    LogEntry e = log.entries[0];
    const std::string& name = log.interfaces[e.iface];
    auto it = std::find(accepted.interfaces.begin(), accepted.interfaces.end(), name);
    e.iface = static_cast<std::uint16_t>(it - accepted.interfaces.begin());
    if (it == accepted.interfaces.end()) accepted.interfaces.push_back(name);
    accepted.entries.push_back(e);
  }
  ASSERT_GT(accepted.entries.size(), 10U);
  expect_log2long_agrees(accepted, temp_path("mutated"), "mutated lines");
}

TEST(CandumpCanUtils, GeneratorScriptOutputIsReadFully) {
  // scripts/gen_candump.py writes what candump writes: our reader takes every line of every
  // profile and flavour, and can-utils decodes its frames like we do.
  if (!have_tool("/usr/bin/python3")) GTEST_SKIP() << "no /usr/bin/python3";
  const std::string script = std::string(ILCAN_SOURCE_DIR) + "/scripts/gen_candump.py";
  for (const char* args : {"", "--flavor new --ns --direction", "--profile python-can"}) {
    const std::string path = temp_path("gen");
    run("/usr/bin/python3 '" + script + "' --frames 30000 --seed 7 " + args + " -o '" + path + "'");
    const CandumpLog log = read_candump_file(path);
    std::size_t frames = 0;
    for (const LogEntry& e : log.entries) frames += e.kind == Kind::kFrame ? 1U : 0U;
    EXPECT_EQ(frames, 30000U) << args;
    EXPECT_EQ(log.ignored_lines, 0U) << args;
    EXPECT_EQ(log.interfaces, (std::vector<std::string>{"can1", "can0", "canfd0"})) << args;
    std::ifstream in(path);
    std::stringstream ss;
    ss << in.rdbuf();
    EXPECT_EQ(format_candump(log), ss.str()) << args;
    std::remove(path.c_str());
    if (have_tool("/usr/bin/log2long")) expect_log2long_agrees(log, path, args);
  }
}

TEST(CandumpPythonCan, CanutilsLogReaderReadsTheSameFrames) {
  // python-can 4.1 (Debian's python3-can) reads classic and FD data frames; it is the other
  // reader of our traces, so it must see what we see.
  if (!have_tool("/usr/bin/python3") ||
      std::system("/usr/bin/python3 -c 'import can' >/dev/null 2>&1") != 0)
    GTEST_SKIP() << "no python3-can";
  Gen gen(ilcan::test::seed() + 60);
  CandumpLog log = gen.log(3000);
  std::vector<LogEntry> kept;  // what python-can understands: data frames, decimal flags
  for (LogEntry e : log.entries) {
    if (e.kind != Kind::kFrame || e.frame.remote() || e.frame.error() || e.frame.fd_flags > 9)
      continue;
    if (!e.frame.extended() && !e.frame.fd() && e.frame.len == 8) e.frame.len8_dlc = 0;
    e.frame.len8_dlc = 0;
    kept.push_back(e);
  }
  log.entries = kept;
  const std::string path = temp_path("pycan");
  write_file(path, format_candump(log));
  const std::string py =
      "import can,sys\n"
      "for m in can.io.CanutilsLogReader(sys.argv[1]):\n"
      "  print('%r %s %X %d %d %d %d %d %s' % (m.timestamp, m.channel, m.arbitration_id,"
      " m.is_extended_id,"
      " m.is_fd, m.bitrate_switch, m.error_state_indicator, m.is_rx, m.data.hex().upper()))\n";
  write_file(path + ".py", py);
  const std::vector<std::string> out =
      lines_of(run("/usr/bin/python3 '" + path + ".py' '" + path + "'"));
  std::remove(path.c_str());
  std::remove((path + ".py").c_str());
  ASSERT_EQ(out.size(), log.entries.size());
  for (std::size_t i = 0; i < out.size(); ++i) {
    const LogEntry& e = log.entries[i];
    const CanFrame& f = e.frame;
    std::string data;
    static constexpr char kHexDigits[] = "0123456789ABCDEF";
    for (std::size_t k = 0; k < f.len; ++k) {
      data += kHexDigits[f.data[k] >> 4U];
      data += kHexDigits[f.data[k] & 0xFU];
    }
    char want[256];
    std::snprintf(want, sizeof want, "t %s %X %d %d %d %d %d %s", log.interfaces[e.iface].c_str(),
                  f.id, f.extended() ? 1 : 0, f.fd() ? 1 : 0,
                  f.fd() && (f.fd_flags & kBrs) != 0 ? 1 : 0,
                  f.fd() && (f.fd_flags & kEsi) != 0 ? 1 : 0, e.dir == LogDirection::kTx ? 0 : 1,
                  data.c_str());
    const std::vector<std::string> got = tokens(out[i]);
    const std::vector<std::string> exp = tokens(want);
    ASSERT_EQ(got.size(), exp.size()) << out[i] << " vs " << want;
    for (std::size_t k = 1; k < exp.size(); ++k)
      EXPECT_EQ(got[k], exp[k]) << out[i] << " vs " << want;
    // python-can keeps the time as a float of seconds.
    const double t = static_cast<double>(e.sec) + static_cast<double>(e.nsec) * 1e-9;
    EXPECT_NEAR(std::stod(got[0]), t, std::max(1e-6, t * 1e-15)) << out[i];
  }
}

}  // namespace
}  // namespace ilcan::drivers
