// Vector BLF (binary logging format) into a CandumpLog (trace_formats.hpp).
//
// The layout, as Vector's tools and python-can's BLFWriter write it (no public specification;
// python-can documents it after Toby Lorenz' "Vector BLF" library), little endian throughout:
//   file header   "LOGG", u32 header size (144), 8 bytes of versions, u64 file size, u64
//                 uncompressed size,
//                 u32 object count, u32 objects read, SYSTEMTIME start (byte 40), stop
//                 (SYSTEMTIME: u16 year, month, weekday, day, hour, minute, second, ms)
//   objects       "LOBJ", u16 header size, u16 header version, u32 object size, u32 type,
//                 then the rest of the object; object size % 4 padding bytes follow it.
//   LOG_CONTAINER (type 10, header size 16): u16 method (0 stored, 2 zlib), 6 bytes, u32
//                 uncompressed size, 4 bytes, then the data: more objects, one of which may
//                 continue in the next container.
//   inner objects header version 1: u32 flags (1: time in 10 µs, 2: in ns), u16 client,
//                 u16 version, u64 time since the start; version 2: u32 flags, u8 time status,
//                 u8, u16 version, u64 time, u64 original time. The body starts at header size.
//   CAN_MESSAGE (1), CAN_MESSAGE2 (86): u16 channel, u8 flags (1 Tx, 0x80 remote), u8 DLC,
//                 u32 id (bit 31: 29-bit), 8 data bytes.
//   CAN_ERROR_EXT (73): u16 channel, ...: an error frame.
//   CAN_FD_MESSAGE (100): u16 channel, u8 flags, u8 DLC, u32 id, u32 frame length, u8 bit count,
//                 u8 FD flags (1 EDL, 2 BRS, 4 ESI), u8 valid bytes, 5 bytes, 64 data bytes.
//   CAN_FD_MESSAGE_64 (101): u8 channel, u8 DLC, u8 valid bytes, u8 tx count, u32 id, u32 frame
//                 length, u32 flags (0x10 remote, 0x1000 EDL, 0x2000 BRS, 0x4000 ESI), 4 × u32
//                 timings, u16 bit count, u8 direction (1 Tx), u8, u32 CRC, then the data.
// Other object types are events: counted in ignored_lines. The channel n becomes "can<n-1>"
// and the start time is taken as UTC, as for ASC and TRC.
#include <fcntl.h>
#include <unistd.h>
#include <zlib.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <limits>
#include <string>
#include <string_view>
#include <vector>

#include "ilcan/drivers/error_frame.hpp"
#include "ilcan/drivers/trace_formats.hpp"
#include "trace_text.hpp"

namespace ilcan::drivers {
namespace detail {
namespace {

constexpr std::uint32_t kCanMessage = 1;
constexpr std::uint32_t kLogContainer = 10;
constexpr std::uint32_t kCanErrorExt = 73;
constexpr std::uint32_t kCanMessage2 = 86;
constexpr std::uint32_t kCanFdMessage = 100;
constexpr std::uint32_t kCanFdMessage64 = 101;
constexpr std::size_t kBaseHeader = 16;            // "LOBJ" … type
constexpr std::size_t kFileHeaderMin = 72;         // up to the stop time
constexpr std::uint32_t kMaxObject = 64U << 20U;   // larger: a corrupt size, not a container

std::uint16_t u16(const unsigned char* p) noexcept {
  return static_cast<std::uint16_t>(p[0] | (p[1] << 8U));
}
std::uint32_t u32(const unsigned char* p) noexcept {
  return static_cast<std::uint32_t>(p[0]) | (static_cast<std::uint32_t>(p[1]) << 8U) |
         (static_cast<std::uint32_t>(p[2]) << 16U) | (static_cast<std::uint32_t>(p[3]) << 24U);
}
std::uint64_t u64(const unsigned char* p) noexcept {
  return static_cast<std::uint64_t>(u32(p)) | (static_cast<std::uint64_t>(u32(p + 4)) << 32U);
}
const unsigned char* bytes(std::string_view s) noexcept {
  return reinterpret_cast<const unsigned char*>(s.data());
}

class BlfParser {
 public:
  BlfParser(CandumpLog& log, std::string_view file, const ReadOptions& opts)
      : log_(log), file_(file), opts_(opts) {}

  //! The file header (at least its first kFileHeaderMin bytes); returns its size, 0 on error.
  std::size_t header(std::string_view h) {
    if (h.substr(0, 4) != "LOGG") {
      fatal(0, "the signature 'LOGG' of a BLF file header", h.substr(0, 4));
      return 0;
    }
    if (h.size() < kFileHeaderMin) {
      fatal(0, "a BLF file header of at least 72 bytes", std::to_string(h.size()) + " bytes");
      return 0;
    }
    const std::uint32_t size = u32(bytes(h) + 4);
    if (size < kFileHeaderMin || size > 4096) {
      fatal(0, "a file header size of 72..4096 bytes", std::to_string(size));
      return 0;
    }
    const unsigned char* st = bytes(h) + 40;  // the start SYSTEMTIME (the stop one follows)
    const unsigned year = u16(st), month = u16(st + 2), day = u16(st + 6);
    const std::int64_t ms_of_day = ((u16(st + 8) * 60LL + u16(st + 10)) * 60LL + u16(st + 12)) *
                                       1000LL + u16(st + 14);
    // python-can writes 0s for a start that is no Unix time; an impossible date is taken as 0.
    if (year >= 1970 && year <= 2200 && month >= 1 && month <= 12 && day >= 1 && day <= 31 &&
        ms_of_day < 86'400'000LL)
      start_ns_ = civil_to_ns(static_cast<int>(year), month, day, ms_of_day * 1'000'000LL);
    return size;
  }

  //! One object of the file, whole (its base header included), at byte `offset`.
  void outer(std::string_view obj, std::uint64_t offset) {
    ++objects_;
    const std::uint32_t type = u32(bytes(obj) + 12);
    if (type != kLogContainer) {
      ++log_.ignored_lines;
      return;
    }
    if (obj.size() < kBaseHeader + 16) return bad(offset, "a LOG_CONTAINER of at least 32 bytes",
                                                  std::to_string(obj.size()) + " bytes");
    const unsigned char* c = bytes(obj) + kBaseHeader;
    const std::uint16_t method = u16(c);
    const std::uint32_t size = u32(c + 8);
    const std::string_view payload = obj.substr(kBaseHeader + 16);
    if (method == 0) return inner(payload, offset);
    if (method != 2) return bad(offset, "compression method 0 (none) or 2 (zlib)",
                                std::to_string(method));
    if (size > kMaxObject) return bad(offset, "an uncompressed size of at most 64 MiB",
                                      std::to_string(size));
    unzipped_.resize(size);
    uLongf got = size;
    const int rc = ::uncompress(reinterpret_cast<Bytef*>(unzipped_.data()), &got,
                                reinterpret_cast<const Bytef*>(payload.data()),
                                static_cast<uLong>(payload.size()));
    if (rc != Z_OK || got != size)
      return bad(offset, "zlib data of " + std::to_string(size) + " bytes",
                 rc == Z_OK ? std::to_string(got) + " bytes" : std::string(zError(rc)));
    inner(std::string_view(unzipped_.data(), size), offset);
  }

  //! The end of the file: an object cut off in the last container is an error.
  void finish() {
    if (tail_.size() >= 8 && std::string_view(tail_).find("LOBJ") != std::string::npos)
      bad(0, "a whole object before the end of the file",
          "an object cut off (" + std::to_string(tail_.size()) + " bytes)");
  }

  [[nodiscard]] std::size_t objects() const noexcept { return objects_; }

  void fatal(std::uint64_t offset, const std::string& expected, std::string_view found) {
    throw CandumpError(std::string(file_), objects_ + 1,
                       "byte " + std::to_string(offset) + ": expected " + expected +
                           " but found " + quote_field(found));
  }

 private:
  void bad(std::uint64_t offset, const std::string& expected, std::string_view found) {
    bad_line(log_, opts_, file_, objects_, "byte " + std::to_string(offset) + ": expected " +
                                               expected + " but found " + quote_field(found));
  }

  // The objects of a container's data, after what the previous one left over.
  void inner(std::string_view data, std::uint64_t offset) {
    std::string_view d = data;
    if (!tail_.empty()) {
      tail_.append(data);
      d = tail_;
    }
    std::size_t pos = 0;
    while (true) {
      // Objects are padded to 4 bytes, some writers differ: the next "LOBJ" within 8 bytes.
      std::size_t at = d.substr(pos, std::min<std::size_t>(d.size() - pos, 11)).find("LOBJ");
      if (at == std::string_view::npos) {
        if (d.size() - pos < 11) break;  // continues in the next container
        bad(offset, "an object signature 'LOBJ'", d.substr(pos, 4));
        pos = d.size();
        break;
      }
      at += pos;
      if (d.size() - at < kBaseHeader) {
        pos = at;
        break;
      }
      const unsigned char* h = bytes(d) + at;
      const std::uint16_t header_size = u16(h + 4);
      const std::uint16_t version = u16(h + 6);
      const std::uint32_t size = u32(h + 8);
      const std::uint32_t type = u32(h + 12);
      if (size < kBaseHeader || size > kMaxObject || header_size < kBaseHeader ||
          header_size > size) {
        ++objects_;
        bad(offset, "an object size >= its header size >= 16 bytes",
            std::to_string(size) + " / " + std::to_string(header_size));
        pos = at + 4;  // look for the next signature
        continue;
      }
      if (d.size() - at < size) {
        pos = at;
        break;  // continues in the next container
      }
      ++objects_;
      object(type, version, d.substr(at, header_size), d.substr(at + header_size,
                                                                size - header_size), offset);
      pos = at + size;
    }
    std::string rest(d.substr(std::min(pos, d.size())));
    tail_ = std::move(rest);
  }

  void object(std::uint32_t type, std::uint16_t version, std::string_view head,
              std::string_view body, std::uint64_t offset) {
    if (type != kCanMessage && type != kCanMessage2 && type != kCanErrorExt &&
        type != kCanFdMessage && type != kCanFdMessage64) {
      ++log_.ignored_lines;
      return;
    }
    if ((version != 1 && version != 2) || head.size() < kBaseHeader + 16)
      return bad(offset, "object header version 1 or 2 of at least 32 bytes",
                 std::to_string(version) + " / " + std::to_string(head.size()) + " bytes");
    const std::uint32_t tflags = u32(bytes(head) + 16);
    const std::uint64_t stamp = u64(bytes(head) + 24);
    const std::uint64_t unit = tflags == 1 ? 10'000U : 1U;  // 10 µs or ns
    std::int64_t t = 0;
    if (stamp > static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max()) / unit ||
        __builtin_add_overflow(start_ns_, static_cast<std::int64_t>(stamp * unit), &t))
      return bad(offset, "a time before the year 2262", std::to_string(stamp));
    const unsigned char* b = bytes(body);
    CanFrame fr;
    std::uint32_t channel = 0;
    LogDirection dir = LogDirection::kRx;
    const auto need = [&](std::size_t n) {
      if (body.size() >= n) return true;
      bad(offset, "a body of at least " + std::to_string(n) + " bytes for object type " +
                      std::to_string(type),
          std::to_string(body.size()) + " bytes");
      return false;
    };
    const auto ident = [&](std::uint32_t raw) {
      fr.id = raw & ((raw & 0x80000000U) != 0 ? kExtendedIdMask : kStandardIdMask);
      if ((raw & 0x80000000U) != 0) fr.flags |= kExtended;
    };
    switch (type) {
      case kCanMessage:
      case kCanMessage2: {
        if (!need(16)) return;
        channel = u16(b);
        const std::uint8_t flags = b[2], dlc = b[3];
        ident(u32(b + 4));
        if ((flags & 0x01U) != 0) dir = LogDirection::kTx;
        if (dlc > 15) return bad(offset, "a DLC 0..15", std::to_string(dlc));
        fr.len = static_cast<std::uint8_t>(std::min<unsigned>(dlc, 8));
        if (dlc > 8) fr.len8_dlc = dlc;
        if ((flags & 0x80U) != 0) {
          fr.flags |= kRemote;
        } else {
          std::memcpy(fr.data.data(), b + 8, fr.len);
        }
        break;
      }
      case kCanErrorExt:
        if (!need(2)) return;
        channel = u16(b);
        fr.flags = kError;
        fr.id = kErrProt | kErrBusError;
        fr.len = 8;
        break;
      case kCanFdMessage: {
        if (!need(84)) return;
        channel = u16(b);
        const std::uint8_t flags = b[2], dlc = b[3], fd = b[13], valid = b[14];
        ident(u32(b + 4));
        if ((flags & 0x01U) != 0) dir = LogDirection::kTx;
        if (!fd_body(fr, (flags & 0x80U) != 0, (fd & 1U) != 0, (fd & 2U) != 0, (fd & 4U) != 0, dlc,
                     valid, body.substr(20), offset))
          return;
        break;
      }
      case kCanFdMessage64: {
        if (!need(40)) return;
        channel = b[0];
        const std::uint8_t dlc = b[1], valid = b[2];
        ident(u32(b + 4));
        const std::uint32_t flags = u32(b + 12);
        if (b[34] != 0) dir = LogDirection::kTx;
        if (!fd_body(fr, (flags & 0x10U) != 0, (flags & 0x1000U) != 0, (flags & 0x2000U) != 0,
                     (flags & 0x4000U) != 0, dlc, valid, body.substr(40), offset))
          return;
        break;
      }
      default:
        return;
    }
    if (channel == 0) return bad(offset, "a channel number from 1", "0");
    LogEntry e = LogEntry::frame_entry(fr, t, channels_.iface(log_, channel), dir, 9);
    e.name_width = 0;
    log_.time_steps.step(t, previous_ns_, objects_);
    previous_ns_ = t;
    log_.entries.push_back(e);
  }

  // The payload of an FD object: an FD frame of valid bytes, or a classic one inside it.
  bool fd_body(CanFrame& fr, bool remote, bool edl, bool brs, bool esi, std::uint8_t dlc,
               std::uint8_t valid, std::string_view data, std::uint64_t offset) {
    if (dlc > 15) {
      bad(offset, "a DLC 0..15", std::to_string(dlc));
      return false;
    }
    if (edl) {
      fr.flags |= kFd;
      fr.fd_flags = static_cast<std::uint8_t>(kFdf | (brs ? kBrs : 0) | (esi ? kEsi : 0));
      fr.len = fd_dlc_to_len(dlc);
    } else {
      fr.len = static_cast<std::uint8_t>(std::min<unsigned>(dlc, 8));
      if (dlc > 8) fr.len8_dlc = dlc;
      if (remote) {
        fr.flags |= kRemote;
        return true;
      }
    }
    if (valid < fr.len || data.size() < fr.len) {
      bad(offset, std::to_string(fr.len) + " data bytes for DLC " + std::to_string(dlc),
          std::to_string(std::min<std::size_t>(valid, data.size())) + " bytes");
      return false;
    }
    std::memcpy(fr.data.data(), data.data(), fr.len);
    return true;
  }

  CandumpLog& log_;
  std::string_view file_;
  ReadOptions opts_;
  ChannelMap channels_;
  std::int64_t start_ns_ = 0;
  std::int64_t previous_ns_ = std::numeric_limits<std::int64_t>::min();
  std::size_t objects_ = 0;
  std::string tail_;
  std::string unzipped_;
};

// The objects of a file: the size in each base header, padding after each.
class OuterObjects {
 public:
  explicit OuterObjects(BlfParser& p) : p_(p) {}
  //! Bytes at file offset `offset`; returns how many were taken (the rest waits for more).
  std::size_t feed(std::string_view d, std::uint64_t offset, bool at_end) {
    std::size_t pos = 0;
    while (true) {
      if (skip_ > 0) {
        const std::size_t n = std::min<std::size_t>(skip_, d.size() - pos);
        pos += n;
        skip_ -= n;
        if (skip_ > 0) return pos;
      }
      if (d.size() - pos < kBaseHeader) {
        if (at_end && pos < d.size() && d.find_first_not_of('\0', pos) != std::string_view::npos)
          p_.fatal(offset + pos, "a whole object header (16 bytes)",
                   std::to_string(d.size() - pos) + " bytes");
        return pos;
      }
      const std::string_view h = d.substr(pos, kBaseHeader);
      if (h.substr(0, 4) != "LOBJ") p_.fatal(offset + pos, "an object signature 'LOBJ'", h.substr(0, 4));
      const std::uint32_t size = u32(bytes(h) + 8);
      if (size < kBaseHeader || size > kMaxObject)
        p_.fatal(offset + pos, "an object size of 16 bytes .. 64 MiB", std::to_string(size));
      if (d.size() - pos < size) {
        if (at_end)
          p_.fatal(offset + pos, "an object of " + std::to_string(size) + " bytes",
                   "the end of the file after " + std::to_string(d.size() - pos));
        return pos;
      }
      p_.outer(d.substr(pos, size), offset + pos);
      pos += size;
      skip_ = size % 4;
    }
  }

 private:
  BlfParser& p_;
  std::size_t skip_ = 0;
};

}  // namespace

CandumpLog stream_blf_file(const std::string& path, ReadOptions opts, const EntrySink& on_batch) {
  Fd file;
  file.fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (file.fd < 0) throw_errno("open", path, errno);
  CandumpLog log;
  log.entries.reserve(kTextBatchEntries);
  BlfParser parser(log, path, opts);
  OuterObjects objects(parser);
  std::string buf;
  std::vector<char> chunk(256U << 10U);
  std::uint64_t offset = 0;  // file offset of buf[0]
  std::size_t header = 0;
  bool at_end = false;
  while (!at_end) {
    const ssize_t n = ::read(file.fd, chunk.data(), chunk.size());
    if (n < 0) {
      if (errno == EINTR) continue;
      throw_errno("read", path, errno);
    }
    at_end = n == 0;
    buf.append(chunk.data(), static_cast<std::size_t>(n));
    std::size_t used = 0;
    if (header == 0) {
      if (buf.size() < kFileHeaderMin && !at_end) continue;
      header = parser.header(buf);
      if (buf.size() < header && !at_end) {
        header = 0;
        continue;
      }
      used = std::min(header, buf.size());
    }
    used += objects.feed(std::string_view(buf).substr(used), offset + used, at_end);
    buf.erase(0, used);
    offset += used;
    if (log.entries.size() >= kTextBatchEntries || (at_end && !log.entries.empty())) {
      on_batch(log);
      log.entries.clear();
    }
  }
  parser.finish();
  log.entries.shrink_to_fit();
  return log;
}

CandumpLog read_blf_file(const std::string& path, ReadOptions opts) {
  CandumpLog whole;
  CandumpLog rest = stream_blf_file(path, opts, [&](const CandumpLog& b) {
    whole.entries.insert(whole.entries.end(), b.entries.begin(), b.entries.end());
  });
  rest.entries = std::move(whole.entries);
  return rest;
}

}  // namespace detail

CandumpLog parse_blf(std::string_view data, std::string_view name, ReadOptions opts) {
  CandumpLog log;
  detail::BlfParser parser(log, name, opts);
  const std::size_t header = parser.header(data);
  detail::OuterObjects objects(parser);
  if (header <= data.size()) (void)objects.feed(data.substr(header), header, true);
  parser.finish();
  return log;
}

}  // namespace ilcan::drivers
