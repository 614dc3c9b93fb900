#include "ilcan/sim/sdo_server.hpp"

#include <algorithm>
#include <limits>

#include "ilcan/drivers/canopen.hpp"

namespace ilcan::sim {
namespace co = ilcan::drivers::canopen;

namespace {

void put_u32(std::uint32_t v, std::uint8_t* p) noexcept {
  for (int i = 0; i < 4; ++i) p[i] = static_cast<std::uint8_t>(v >> (8 * i));
}

std::uint32_t get_u32(const std::uint8_t* p) noexcept {
  return static_cast<std::uint32_t>(p[0]) | (static_cast<std::uint32_t>(p[1]) << 8) |
         (static_cast<std::uint32_t>(p[2]) << 16) | (static_cast<std::uint32_t>(p[3]) << 24);
}

//! Response header: command byte, then the multiplexer (index LE, subindex).
void header(SdoPayload& r, std::uint8_t cmd, std::uint16_t index, std::uint8_t sub) noexcept {
  r.fill(0);
  r[0] = cmd;
  r[1] = static_cast<std::uint8_t>(index & 0xFFU);
  r[2] = static_cast<std::uint8_t>(index >> 8);
  r[3] = sub;
}

}  // namespace

bool SdoServer::abort(std::uint16_t index, std::uint8_t sub, std::uint32_t code,
                      SdoPayload& r) noexcept {
  header(r, static_cast<std::uint8_t>(co::kScsAbort << 5), index, sub);
  put_u32(code, r.data() + 4);
  mode_ = Mode::kIdle;
  ++stats_.aborts_sent;
  return true;
}

bool SdoServer::on_request(std::span<const std::uint8_t, 8> q, std::int64_t now_ns,
                           SdoPayload& r) noexcept {
  ++stats_.requests;
  switch (q[0] >> 5) {
    case co::kCcsInitiateDownload:
      return initiate_download(q, now_ns, r);
    case co::kCcsDownloadSegment:
      return download_segment(q, now_ns, r);
    case co::kCcsInitiateUpload:
      return initiate_upload(q, now_ns, r);
    case co::kCcsUploadSegment:
      return upload_segment(q, now_ns, r);
    case co::kCcsAbort:
      ++stats_.aborts_received;
      mode_ = Mode::kIdle;
      return false;
    default: {  // block upload/download (5, 6) and 7: not implemented
      const auto index = static_cast<std::uint16_t>(q[1] | (q[2] << 8));
      return abort(index, q[3], co::kAbortCommand, r);
    }
  }
}

bool SdoServer::initiate_download(std::span<const std::uint8_t, 8> q, std::int64_t now,
                                  SdoPayload& r) noexcept {
  mode_ = Mode::kIdle;  // a new initiate drops the transfer in progress
  const auto index = static_cast<std::uint16_t>(q[1] | (q[2] << 8));
  const std::uint8_t sub = q[3];
  const ObjectId id = od_->find(index, sub);
  if (id == kNoObject)
    return abort(index, sub, od_->has_index(index) ? co::kAbortNoSubindex : co::kAbortNoObject, r);
  if (!writable(od_->spec(id).access)) return abort(index, sub, co::kAbortReadOnly, r);
  const bool expedited = (q[0] & 0x02) != 0;
  const bool size_indicated = (q[0] & 0x01) != 0;
  const std::size_t cap = od_->capacity(id);
  const bool is_text = od_->spec(id).type == DataType::kVisibleString;

  if (expedited) {
    std::size_t n = 4;
    if (size_indicated) {
      n = 4U - ((q[0] >> 2) & 0x03U);
    } else if (!is_text) {
      n = std::min<std::size_t>(cap, 4);  // size not indicated: the object's own size
    }
    const std::uint32_t code = writer_->sdo_write(id, q.subspan(4, n));
    if (code != 0) return abort(index, sub, code, r);
    header(r, static_cast<std::uint8_t>(co::kScsInitiateDownload << 5), index, sub);
    return true;
  }

  // Segmented: check the indicated size up front, then collect segments.
  std::size_t size = 0;
  if (size_indicated) {
    size = get_u32(q.data() + 4);
    if (size > cap) return abort(index, sub, co::kAbortTooLong, r);
    if (!is_text && size < cap) return abort(index, sub, co::kAbortTooShort, r);
  }
  mode_ = Mode::kDownload;
  id_ = id;
  index_ = index;
  sub_ = sub;
  toggle_ = 0;
  size_known_ = size_indicated;
  size_ = size;
  done_ = 0;
  deadline_ns_ = now + timeout_ns_;
  header(r, static_cast<std::uint8_t>(co::kScsInitiateDownload << 5), index, sub);
  return true;
}

bool SdoServer::download_segment(std::span<const std::uint8_t, 8> q, std::int64_t now,
                                 SdoPayload& r) noexcept {
  if (mode_ != Mode::kDownload) {
    const bool other = mode_ != Mode::kIdle;
    return abort(other ? index_ : 0, other ? sub_ : 0, co::kAbortCommand, r);
  }
  const auto t = static_cast<std::uint8_t>((q[0] >> 4) & 0x01U);
  if (t != toggle_) return abort(index_, sub_, co::kAbortToggle, r);
  const std::size_t n = 7U - ((q[0] >> 1) & 0x07U);
  const bool last = (q[0] & 0x01) != 0;
  const std::size_t cap = od_->capacity(id_);
  if (done_ + n > cap || (size_known_ && done_ + n > size_))
    return abort(index_, sub_, co::kAbortTooLong, r);
  std::copy_n(q.data() + 1, n, buffer_.data() + done_);
  done_ += n;
  toggle_ ^= 1U;
  deadline_ns_ = now + timeout_ns_;
  if (last) {
    if (size_known_ && done_ != size_) return abort(index_, sub_, co::kAbortTypeLength, r);
    const std::uint32_t code =
        writer_->sdo_write(id_, std::span<const std::uint8_t>(buffer_.data(), done_));
    if (code != 0) return abort(index_, sub_, code, r);
    mode_ = Mode::kIdle;
  }
  r.fill(0);
  r[0] =
      static_cast<std::uint8_t>((co::kScsDownloadSegment << 5) | (static_cast<unsigned>(t) << 4));
  return true;
}

bool SdoServer::initiate_upload(std::span<const std::uint8_t, 8> q, std::int64_t now,
                                SdoPayload& r) noexcept {
  mode_ = Mode::kIdle;
  const auto index = static_cast<std::uint16_t>(q[1] | (q[2] << 8));
  const std::uint8_t sub = q[3];
  const ObjectId id = od_->find(index, sub);
  if (id == kNoObject)
    return abort(index, sub, od_->has_index(index) ? co::kAbortNoSubindex : co::kAbortNoObject, r);
  if (!readable(od_->spec(id).access)) return abort(index, sub, co::kAbortWriteOnly, r);
  const std::span<const std::uint8_t> value = od_->bytes(id);
  if (!value.empty() && value.size() <= 4) {
    // Expedited, size indicated: 0x43 / 0x47 / 0x4B / 0x4F for 4 / 3 / 2 / 1 bytes.
    header(r,
           static_cast<std::uint8_t>((co::kScsInitiateUpload << 5) | ((4U - value.size()) << 2) |
                                     0x03U),
           index, sub);
    std::copy(value.begin(), value.end(), r.begin() + 4);
    return true;
  }
  // Segmented (also for an empty string): snapshot the value so the segments are consistent.
  std::copy(value.begin(), value.end(), buffer_.begin());
  mode_ = Mode::kUpload;
  id_ = id;
  index_ = index;
  sub_ = sub;
  toggle_ = 0;
  size_ = value.size();
  done_ = 0;
  deadline_ns_ = now + timeout_ns_;
  header(r, static_cast<std::uint8_t>((co::kScsInitiateUpload << 5) | 0x01U), index, sub);
  put_u32(static_cast<std::uint32_t>(size_), r.data() + 4);
  return true;
}

bool SdoServer::upload_segment(std::span<const std::uint8_t, 8> q, std::int64_t now,
                               SdoPayload& r) noexcept {
  if (mode_ != Mode::kUpload) {
    const bool other = mode_ != Mode::kIdle;
    return abort(other ? index_ : 0, other ? sub_ : 0, co::kAbortCommand, r);
  }
  const auto t = static_cast<std::uint8_t>((q[0] >> 4) & 0x01U);
  if (t != toggle_) return abort(index_, sub_, co::kAbortToggle, r);
  const std::size_t n = std::min<std::size_t>(7, size_ - done_);
  const bool last = done_ + n == size_;
  r.fill(0);
  r[0] = static_cast<std::uint8_t>((co::kScsUploadSegment << 5) | (static_cast<unsigned>(t) << 4) |
                                   ((7U - n) << 1) | (last ? 1U : 0U));
  std::copy_n(buffer_.data() + done_, n, r.data() + 1);
  done_ += n;
  toggle_ ^= 1U;
  deadline_ns_ = now + timeout_ns_;
  if (last) mode_ = Mode::kIdle;
  return true;
}

bool SdoServer::on_timer(std::int64_t now_ns, SdoPayload& r) noexcept {
  if (mode_ == Mode::kIdle || now_ns < deadline_ns_) return false;
  ++stats_.timeouts;
  return abort(index_, sub_, co::kAbortTimeout, r);
}

std::int64_t SdoServer::deadline_ns() const noexcept {
  return mode_ == Mode::kIdle ? std::numeric_limits<std::int64_t>::max() : deadline_ns_;
}

}  // namespace ilcan::sim
