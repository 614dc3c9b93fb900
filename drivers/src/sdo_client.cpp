// SDO client state machine (sdo_client.hpp). Byte 0 of each frame (CiA 301 §7.2.4.3):
//   initiate download   request 001x nnes   response 0110 0000
//   download segment    request 000t nnnc   response 001t 0000
//   initiate upload     request 0100 0000   response 010x nnes
//   upload segment      request 011t 0000   response 000t nnnc
//   abort               1000 0000, then index, sub-index, abort code
#include "ilcan/drivers/sdo_client.hpp"

#include <algorithm>
#include <stdexcept>

#include "canopen_text.hpp"

namespace ilcan::drivers::canopen {
namespace {

constexpr std::uint8_t cs_byte(std::uint8_t cs) noexcept {
  return static_cast<std::uint8_t>(cs << 5);
}

constexpr std::uint32_t mux(std::uint16_t index, std::uint8_t sub) noexcept {
  return (static_cast<std::uint32_t>(index) << 8) | sub;
}

std::string_view scs_name(std::uint32_t scs) noexcept {
  switch (scs) {
    case kScsUploadSegment:
      return "upload segment response";
    case kScsDownloadSegment:
      return "download segment response";
    case kScsInitiateUpload:
      return "initiate upload response";
    case kScsInitiateDownload:
      return "initiate download response";
    case kScsAbort:
      return "abort";
    case 5:
      return "block upload";
    case 6:
      return "block download";
    default:
      return "invalid";
  }
}

}  // namespace

std::string_view to_string(SdoStatus s) noexcept {
  switch (s) {
    case SdoStatus::kIdle:
      return "idle";
    case SdoStatus::kInProgress:
      return "in progress";
    case SdoStatus::kDone:
      return "done";
    case SdoStatus::kAborted:
      return "aborted";
    case SdoStatus::kTimedOut:
      return "timed out";
  }
  return "invalid";
}

std::string_view to_string(SdoError e) noexcept {
  switch (e) {
    case SdoError::kNone:
      return "no error";
    case SdoError::kServerAbort:
      return "aborted by the device";
    case SdoError::kTimeout:
      return "timed out";
    case SdoError::kToggle:
      return "toggle bit error";
    case SdoError::kCommand:
      return "unexpected command specifier";
    case SdoError::kMultiplexer:
      return "response for another object";
    case SdoError::kFrameLength:
      return "response not 8 bytes";
    case SdoError::kBufferTooSmall:
      return "upload larger than the buffer";
    case SdoError::kSizeMismatch:
      return "size differs from the indicated size";
    case SdoError::kCancelled:
      return "cancelled";
  }
  return "invalid";
}

SdoClient::SdoClient(CanBus& bus, std::size_t iface, std::uint8_t node)
    : bus_(&bus), iface_(iface), node_(node) {
  if (!valid_node_id(node))
    throw std::invalid_argument("SdoClient: node id must be 1..127, found " + std::to_string(node));
  if (iface >= bus.interface_count())
    throw std::invalid_argument("SdoClient (node " + std::to_string(node) + "): interface " +
                                std::to_string(iface) + " does not exist (the bus has " +
                                std::to_string(bus.interface_count()) + ")");
}

SdoStatus SdoClient::status() const noexcept {
  switch (phase_) {
    case Phase::kIdle:
      return SdoStatus::kIdle;
    case Phase::kUploadInitiate:
    case Phase::kUploadSegment:
    case Phase::kDownloadInitiate:
    case Phase::kDownloadSegment:
      return SdoStatus::kInProgress;
    case Phase::kDone:
      return SdoStatus::kDone;
    case Phase::kAborted:
      return SdoStatus::kAborted;
    case Phase::kTimedOut:
      return SdoStatus::kTimedOut;
  }
  return SdoStatus::kIdle;
}

std::int64_t SdoClient::deadline_ns() const noexcept {
  return (busy() && deadline_armed_) ? deadline_ns_ : kSdoNoDeadline;
}

void SdoClient::begin(SdoDirection dir, std::uint16_t index, std::uint8_t sub, std::int64_t now_ns,
                      std::int64_t timeout_ns) noexcept {
  direction_ = dir;
  index_ = index;
  sub_ = sub;
  transferred_ = 0;
  indicated_ = 0;
  size_indicated_ = false;
  segmented_ = false;
  toggle_ = false;
  last_segment_ = false;
  segments_ = 0;
  timeout_ns_ = timeout_ns;
  deadline_ns_ = now_ns + timeout_ns;
  deadline_armed_ = true;
  error_ = SdoError::kNone;
  abort_code_ = 0;
  expected_ = 0;
  found_ = 0;
  upload_ = {};
  download_ = {};
}

bool SdoClient::start_upload(std::uint16_t index, std::uint8_t sub, std::span<std::uint8_t> out,
                             std::int64_t now_ns, std::int64_t timeout_ns) noexcept {
  if (busy()) return false;
  begin(SdoDirection::kUpload, index, sub, now_ns, timeout_ns);
  upload_ = out;
  phase_ = Phase::kUploadInitiate;
  emit(sdo_frame(sdo_rx_id(node_), cs_byte(kCcsInitiateUpload), index, sub, 0));
  return true;
}

bool SdoClient::start_download(std::uint16_t index, std::uint8_t sub,
                               std::span<const std::uint8_t> data, std::int64_t now_ns,
                               std::int64_t timeout_ns) noexcept {
  if (busy()) return false;
  begin(SdoDirection::kDownload, index, sub, now_ns, timeout_ns);
  download_ = data;
  indicated_ = data.size();
  size_indicated_ = true;
  phase_ = Phase::kDownloadInitiate;
  const std::size_t n = data.size();
  if (n >= 1 && n <= 4) {
    // Expedited, size indicated: n = number of bytes in 4..7 that hold no data.
    std::uint32_t v = 0;
    for (std::size_t i = 0; i < n; ++i) v |= static_cast<std::uint32_t>(data[i]) << (8 * i);
    const auto b0 = static_cast<std::uint8_t>(cs_byte(kCcsInitiateDownload) | ((4 - n) << 2) |
                                              kSdoExpedited | kSdoSizeIndicated);
    emit(sdo_frame(sdo_rx_id(node_), b0, index, sub, v));
  } else {
    segmented_ = true;
    const auto b0 = static_cast<std::uint8_t>(cs_byte(kCcsInitiateDownload) | kSdoSizeIndicated);
    emit(sdo_frame(sdo_rx_id(node_), b0, index, sub, static_cast<std::uint32_t>(n)));
  }
  return true;
}

void SdoClient::emit(const CanFrame& f) noexcept {
  pending_ = f;
  tx_pending_ =
      bus_->send(iface_, std::span<const CanFrame>(&pending_, 1)).status != BusStatus::kOk;
}

void SdoClient::request(const CanFrame& f) noexcept {
  emit(f);
  deadline_armed_ = false;  // armed by the next poll(now)
}

void SdoClient::fail(SdoError e, std::uint32_t code, std::uint32_t expected,
                     std::uint32_t found) noexcept {
  error_ = e;
  abort_code_ = code;
  expected_ = expected;
  found_ = found;
  failed_in_ = phase_;
  phase_ = e == SdoError::kTimeout ? Phase::kTimedOut : Phase::kAborted;
  emit(sdo_abort_frame(sdo_rx_id(node_), index_, sub_, code));
}

bool SdoClient::multiplexer_matches(const CanFrame& f) noexcept {
  if (sdo_index(f) == index_ && sdo_subindex(f) == sub_) return true;
  fail(SdoError::kMultiplexer, kAbortParamIncompatible, mux(index_, sub_),
       mux(sdo_index(f), sdo_subindex(f)));
  return false;
}

bool SdoClient::on_frame(const RxFrame& rx) noexcept {
  const CanFrame& f = rx.frame;
  if (rx.iface != iface_ || rx.tx_echo || f.id != sdo_tx_id(node_) || f.extended() || f.remote() ||
      f.error() || f.fd())
    return false;
  if (!busy()) {
    ++ignored_;
    return false;
  }
  if (f.len != kSdoFrameLength) {
    fail(SdoError::kFrameLength, kAbortGeneral, kSdoFrameLength, f.len);
    return true;
  }
  const std::uint8_t scs = sdo_cs(f.data[0]);
  if (scs == kScsAbort) {
    error_ = SdoError::kServerAbort;
    abort_code_ = sdo_data_u32(f);
    failed_in_ = phase_;
    phase_ = Phase::kAborted;
    return true;
  }
  switch (phase_) {
    case Phase::kUploadInitiate:
      on_upload_initiate(f);
      break;
    case Phase::kUploadSegment:
      on_upload_segment(f);
      break;
    case Phase::kDownloadInitiate:
      on_download_initiate(f);
      break;
    case Phase::kDownloadSegment:
      on_download_segment(f);
      break;
    case Phase::kIdle:
    case Phase::kDone:
    case Phase::kAborted:
    case Phase::kTimedOut:
      break;  // unreachable: busy() checked
  }
  return true;
}

void SdoClient::on_upload_initiate(const CanFrame& f) noexcept {
  const std::uint8_t b0 = f.data[0];
  if (sdo_cs(b0) != kScsInitiateUpload) {
    fail(SdoError::kCommand, kAbortCommand, kScsInitiateUpload, sdo_cs(b0));
    return;
  }
  if (!multiplexer_matches(f)) return;
  size_indicated_ = (b0 & kSdoSizeIndicated) != 0;
  if ((b0 & kSdoExpedited) != 0) {
    const std::size_t n = size_indicated_ ? 4U - ((b0 >> 2) & 0x3U) : 4U;
    indicated_ = n;
    if (n > upload_.size()) {
      fail(SdoError::kBufferTooSmall, kAbortOutOfMemory, static_cast<std::uint32_t>(upload_.size()),
           static_cast<std::uint32_t>(n));
      return;
    }
    std::copy_n(f.data.begin() + 4, n, upload_.begin());
    transferred_ = n;
    phase_ = Phase::kDone;
    return;
  }
  segmented_ = true;
  if (size_indicated_) {
    indicated_ = sdo_data_u32(f);
    if (indicated_ > upload_.size()) {
      fail(SdoError::kBufferTooSmall, kAbortOutOfMemory, static_cast<std::uint32_t>(upload_.size()),
           static_cast<std::uint32_t>(indicated_));
      return;
    }
  }
  phase_ = Phase::kUploadSegment;
  toggle_ = false;
  request(sdo_frame(sdo_rx_id(node_), cs_byte(kCcsUploadSegment), 0, 0, 0));
}

void SdoClient::on_upload_segment(const CanFrame& f) noexcept {
  const std::uint8_t b0 = f.data[0];
  if (sdo_cs(b0) != kScsUploadSegment) {
    fail(SdoError::kCommand, kAbortCommand, kScsUploadSegment, sdo_cs(b0));
    return;
  }
  const bool t = (b0 & kSdoToggle) != 0;
  if (t != toggle_) {
    fail(SdoError::kToggle, kAbortToggle, toggle_ ? 1U : 0U, t ? 1U : 0U);
    return;
  }
  const std::size_t n = 7U - ((b0 >> 1) & 0x7U);  // data bytes in this segment
  const std::size_t total = transferred_ + n;
  if (size_indicated_ && total > indicated_) {
    fail(SdoError::kSizeMismatch, kAbortTooLong, static_cast<std::uint32_t>(indicated_),
         static_cast<std::uint32_t>(total));
    return;
  }
  if (total > upload_.size()) {
    fail(SdoError::kBufferTooSmall, kAbortOutOfMemory, static_cast<std::uint32_t>(upload_.size()),
         static_cast<std::uint32_t>(total));
    return;
  }
  std::copy_n(f.data.begin() + 1, n, upload_.begin() + static_cast<std::ptrdiff_t>(transferred_));
  transferred_ = total;
  ++segments_;
  if ((b0 & kSdoLastSegment) != 0) {
    if (size_indicated_ && transferred_ != indicated_) {
      fail(SdoError::kSizeMismatch, kAbortTooShort, static_cast<std::uint32_t>(indicated_),
           static_cast<std::uint32_t>(transferred_));
      return;
    }
    phase_ = Phase::kDone;
    return;
  }
  toggle_ = !toggle_;
  const auto req =
      static_cast<std::uint8_t>(cs_byte(kCcsUploadSegment) | (toggle_ ? kSdoToggle : 0));
  request(sdo_frame(sdo_rx_id(node_), req, 0, 0, 0));
}

void SdoClient::on_download_initiate(const CanFrame& f) noexcept {
  const std::uint8_t b0 = f.data[0];
  if (sdo_cs(b0) != kScsInitiateDownload) {
    fail(SdoError::kCommand, kAbortCommand, kScsInitiateDownload, sdo_cs(b0));
    return;
  }
  if (!multiplexer_matches(f)) return;
  if (!segmented_) {
    transferred_ = download_.size();
    phase_ = Phase::kDone;
    return;
  }
  phase_ = Phase::kDownloadSegment;
  toggle_ = false;
  send_download_segment();
}

void SdoClient::send_download_segment() noexcept {
  const std::size_t n = std::min<std::size_t>(7, download_.size() - transferred_);
  last_segment_ = transferred_ + n == download_.size();
  CanFrame f;
  f.id = sdo_rx_id(node_);
  f.len = kSdoFrameLength;
  f.data[0] = static_cast<std::uint8_t>(cs_byte(kCcsDownloadSegment) | (toggle_ ? kSdoToggle : 0U) |
                                        ((7U - n) << 1) | (last_segment_ ? kSdoLastSegment : 0U));
  std::copy_n(download_.begin() + static_cast<std::ptrdiff_t>(transferred_), n, f.data.begin() + 1);
  request(f);
}

void SdoClient::on_download_segment(const CanFrame& f) noexcept {
  const std::uint8_t b0 = f.data[0];
  if (sdo_cs(b0) != kScsDownloadSegment) {
    fail(SdoError::kCommand, kAbortCommand, kScsDownloadSegment, sdo_cs(b0));
    return;
  }
  const bool t = (b0 & kSdoToggle) != 0;
  if (t != toggle_) {
    fail(SdoError::kToggle, kAbortToggle, toggle_ ? 1U : 0U, t ? 1U : 0U);
    return;
  }
  transferred_ += std::min<std::size_t>(7, download_.size() - transferred_);
  ++segments_;
  if (last_segment_) {
    phase_ = Phase::kDone;
    return;
  }
  toggle_ = !toggle_;
  send_download_segment();
}

SdoStatus SdoClient::poll(std::int64_t now_ns) noexcept {
  if (tx_pending_)
    tx_pending_ =
        bus_->send(iface_, std::span<const CanFrame>(&pending_, 1)).status != BusStatus::kOk;
  if (busy()) {
    if (!deadline_armed_) {
      deadline_ns_ = now_ns + timeout_ns_;
      deadline_armed_ = true;
    } else if (now_ns >= deadline_ns_) {
      fail(SdoError::kTimeout, kAbortTimeout, 0, 0);
    }
  }
  return status();
}

void SdoClient::cancel(std::uint32_t code) noexcept {
  if (busy()) fail(SdoError::kCancelled, code, 0, 0);
}

void SdoClient::reset() noexcept {
  phase_ = Phase::kIdle;
  error_ = SdoError::kNone;
  abort_code_ = 0;
}

std::string SdoClient::describe() const {
  std::string s = detail::node_name(*bus_, iface_, node_) + ": SDO " +
                  (direction_ == SdoDirection::kUpload ? "upload " : "download ") +
                  detail::object(index_, sub_) + " ";
  const auto code_text = [&] {
    return detail::hex(abort_code_, 8) + " " + std::string(sdo_abort_text(abort_code_));
  };
  const auto of_bytes = [&] {
    return std::to_string(transferred_) +
           (size_indicated_ ? " of " + std::to_string(indicated_) : std::string()) +
           " bytes transferred";
  };
  switch (status()) {
    case SdoStatus::kIdle:
      return s + "not started";
    case SdoStatus::kInProgress:
      return s + "in progress (" + of_bytes() + ", " + std::to_string(segments_) + " segments)";
    case SdoStatus::kDone:
      return s + "done (" + std::to_string(transferred_) + " bytes, " +
             (segmented_ ? "segmented" : "expedited") + ")";
    case SdoStatus::kTimedOut:
      s += "timed out after " + detail::ms(timeout_ns_);
      if (failed_in_ == Phase::kUploadInitiate || failed_in_ == Phase::kDownloadInitiate)
        return s + " (no response)";
      return s + " waiting for the response to segment " + std::to_string(segments_ + 1) + " (" +
             of_bytes() + ")";
    case SdoStatus::kAborted:
      break;
  }
  switch (error_) {
    case SdoError::kServerAbort:
      return s + "aborted by the device: " + code_text();
    case SdoError::kCancelled:
      return s + "cancelled by the master (abort " + code_text() + ")";
    default:
      break;
  }
  s += "aborted by the master (" + code_text() + "): ";
  switch (error_) {
    case SdoError::kToggle:
      return s + "segment " + std::to_string(segments_ + 1) + " toggle bit " +
             std::to_string(expected_) + " expected, found " + std::to_string(found_);
    case SdoError::kCommand:
      return s + std::string(scs_name(expected_)) + " (scs " + std::to_string(expected_) +
             ") expected, found " + std::string(scs_name(found_)) + " (scs " +
             std::to_string(found_) + ")";
    case SdoError::kMultiplexer:
      return s + "response for " +
             detail::object(static_cast<std::uint16_t>(expected_ >> 8),
                            static_cast<std::uint8_t>(expected_ & 0xFFU)) +
             " expected, found " +
             detail::object(static_cast<std::uint16_t>(found_ >> 8),
                            static_cast<std::uint8_t>(found_ & 0xFFU));
    case SdoError::kFrameLength:
      return s + "8-byte response expected, found " + std::to_string(found_) + " bytes";
    case SdoError::kBufferTooSmall:
      return s + "at most " + std::to_string(expected_) + " bytes expected, the device sends " +
             std::to_string(found_);
    case SdoError::kSizeMismatch:
      return s + std::to_string(expected_) + " bytes expected (size indicated by the device), " +
             "segments carry " + std::to_string(found_);
    default:
      return s + std::string(to_string(error_));
  }
}

}  // namespace ilcan::drivers::canopen
