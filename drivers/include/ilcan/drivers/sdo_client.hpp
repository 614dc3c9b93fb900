// SDO client (CiA 301 §7.2.4): expedited and segmented upload and download to one node, as a
// non-blocking state machine.
//
//   start_upload / start_download  →  on_frame(rx) for every received frame  →  poll(now)
//
// The client sends its requests to 0x600+node through the CanBus it was given and takes the
// responses from 0x580+node on its interface; every other frame is ignored, so one receive
// loop can hand every frame to every client. Transfers of 1..4 bytes are expedited, longer
// ones (and empty ones) segmented; toggle bits, command specifiers, the multiplexer
// (index:sub) and the indicated size are checked, and every protocol error answers with an
// SDO abort to the device (CiA 301 table 22 codes) before the client reports kAborted.
//
// Timing: each request (initiate or segment) has `timeout_ns` for its response. The deadline of
// a request sent from on_frame() is armed by the next poll(now), so poll granularity can only
// lengthen a timeout, never shorten it; RxFrame::t_ns is not used (a kernel timestamp is
// CLOCK_REALTIME, the caller's clock need not be). On a timeout the client sends abort
// 0x05040000. A request the bus refuses (TX queue full) is retried by poll().
//
// Buffers are the caller's: an upload writes into `out`, a download reads from `data`; both must
// stay valid until the transfer ends. Everything is noexcept and allocation-free except
// describe() (configure time); see sdo_runner.hpp for the blocking configure-time wrapper.
#pragma once

#include <cstddef>
#include <cstdint>
#include <limits>
#include <span>
#include <string>
#include <string_view>

#include "ilcan/drivers/can_bus.hpp"
#include "ilcan/drivers/can_frame.hpp"
#include "ilcan/drivers/canopen.hpp"

namespace ilcan::drivers::canopen {

//! Default time a request waits for its response [ns] (100 ms).
inline constexpr std::int64_t kSdoDefaultTimeoutNs = 100'000'000;
//! "No deadline armed" [ns].
inline constexpr std::int64_t kSdoNoDeadline = std::numeric_limits<std::int64_t>::max();

//! State of a transfer.
enum class SdoStatus : std::uint8_t {
  kIdle,        //!< nothing started (or reset())
  kInProgress,  //!< waiting for a response (or for the bus to take a request)
  kDone,        //!< transfer complete
  kAborted,     //!< aborted by the device or by the client: see error(), abort_code()
  kTimedOut,    //!< a response did not come in time (abort 0x05040000 sent)
};
[[nodiscard]] std::string_view to_string(SdoStatus s) noexcept;

//! Why a transfer did not complete.
enum class SdoError : std::uint8_t {
  kNone,            //!< no error
  kServerAbort,     //!< the device sent an abort (abort_code() is its code)
  kTimeout,         //!< no response within the timeout (client sent 0x05040000)
  kToggle,          //!< segment response with the wrong toggle bit (client sent 0x05030000)
  kCommand,         //!< unexpected server command specifier (client sent 0x05040001)
  kMultiplexer,     //!< response for another index:sub (client sent 0x06040043)
  kFrameLength,     //!< response not 8 bytes long (client sent 0x08000000)
  kBufferTooSmall,  //!< upload larger than the caller's buffer (client sent 0x05040005)
  kSizeMismatch,    //!< segments add up to more / fewer bytes than indicated (0x06070012/13)
  kCancelled,       //!< cancel() by the caller (client sent the caller's code)
};
[[nodiscard]] std::string_view to_string(SdoError e) noexcept;

enum class SdoDirection : std::uint8_t {
  kUpload,    //!< read from the device
  kDownload,  //!< write to the device
};

// --- Frame helpers (both sides; an SDO frame always carries 8 bytes) -----------------------

//! An 8-byte SDO frame: byte 0, index (LE), sub-index, 4 data bytes (LE).
[[nodiscard]] constexpr CanFrame sdo_frame(std::uint32_t id, std::uint8_t byte0,
                                           std::uint16_t index, std::uint8_t sub,
                                           std::uint32_t data) noexcept {
  CanFrame f;
  f.id = id;
  f.len = kSdoFrameLength;
  f.data[0] = byte0;
  f.data[1] = static_cast<std::uint8_t>(index & 0xFFU);
  f.data[2] = static_cast<std::uint8_t>(index >> 8);
  f.data[3] = sub;
  for (std::size_t i = 0; i < 4; ++i) f.data[4 + i] = static_cast<std::uint8_t>(data >> (8 * i));
  return f;
}
//! An abort transfer frame (`80 ii ii ss cc cc cc cc`) on `id` (0x600+n client, 0x580+n server).
[[nodiscard]] constexpr CanFrame sdo_abort_frame(std::uint32_t id, std::uint16_t index,
                                                 std::uint8_t sub, std::uint32_t code) noexcept {
  return sdo_frame(id, static_cast<std::uint8_t>(kCcsAbort << 5), index, sub, code);
}
//! Index of an initiate or abort SDO frame (bytes 1..2).
[[nodiscard]] constexpr std::uint16_t sdo_index(const CanFrame& f) noexcept {
  return static_cast<std::uint16_t>(f.data[1] | (f.data[2] << 8));
}
//! Sub-index of an initiate or abort SDO frame (byte 3).
[[nodiscard]] constexpr std::uint8_t sdo_subindex(const CanFrame& f) noexcept { return f.data[3]; }
//! Bytes 4..7 as a little-endian U32 (expedited data, size, abort code).
[[nodiscard]] constexpr std::uint32_t sdo_data_u32(const CanFrame& f) noexcept {
  return static_cast<std::uint32_t>(f.data[4]) | (static_cast<std::uint32_t>(f.data[5]) << 8) |
         (static_cast<std::uint32_t>(f.data[6]) << 16) |
         (static_cast<std::uint32_t>(f.data[7]) << 24);
}

// --- The client ------------------------------------------------------------------------------

//! One SDO channel to one node. Not copyable: it holds the caller's buffer spans.
class SdoClient {
 public:
  //! @throws std::invalid_argument when node is not 1..127 or iface is not an interface of bus.
  SdoClient(CanBus& bus, std::size_t iface, std::uint8_t node);
  SdoClient(const SdoClient&) = delete;
  SdoClient& operator=(const SdoClient&) = delete;

  //! Starts reading index:sub into `out` (its size is the largest upload accepted).
  //! Returns false (nothing changed) while a transfer is in progress.
  [[nodiscard]] bool start_upload(std::uint16_t index, std::uint8_t sub,
                                  std::span<std::uint8_t> out, std::int64_t now_ns,
                                  std::int64_t timeout_ns = kSdoDefaultTimeoutNs) noexcept;
  //! Starts writing `data` to index:sub: expedited for 1..4 bytes, segmented otherwise.
  //! Returns false (nothing changed) while a transfer is in progress.
  [[nodiscard]] bool start_download(std::uint16_t index, std::uint8_t sub,
                                    std::span<const std::uint8_t> data, std::int64_t now_ns,
                                    std::int64_t timeout_ns = kSdoDefaultTimeoutNs) noexcept;

  //! Feeds one received frame; frames not from this node's SDO server are ignored.
  //! Returns true when the frame was an SDO response consumed by this transfer.
  bool on_frame(const RxFrame& rx) noexcept;
  //! Arms / checks the deadline, retries a refused request; returns status().
  SdoStatus poll(std::int64_t now_ns) noexcept;
  //! Aborts the transfer in progress with `code` (sent to the device); status kAborted,
  //! error kCancelled. Does nothing when no transfer is in progress.
  void cancel(std::uint32_t code = kAbortGeneral) noexcept;
  //! Back to kIdle (a pending abort frame is still retried by poll()).
  void reset() noexcept;

  [[nodiscard]] SdoStatus status() const noexcept;
  [[nodiscard]] bool busy() const noexcept { return status() == SdoStatus::kInProgress; }
  [[nodiscard]] SdoError error() const noexcept { return error_; }
  //! Abort code sent or received (0 when none).
  [[nodiscard]] std::uint32_t abort_code() const noexcept { return abort_code_; }
  //! CiA 301 text of abort_code().
  [[nodiscard]] std::string_view abort_text() const noexcept { return sdo_abort_text(abort_code_); }
  //! For protocol errors: what was expected and what was found (meaning per SdoError:
  //! toggle bit, command specifier, index<<8|sub, frame length, sizes [bytes]).
  [[nodiscard]] std::uint32_t expected() const noexcept { return expected_; }
  [[nodiscard]] std::uint32_t found() const noexcept { return found_; }

  //! Bytes transferred so far (an upload's result size once kDone) [bytes].
  [[nodiscard]] std::size_t size() const noexcept { return transferred_; }
  //! The uploaded bytes (valid once kDone): the front of the caller's buffer.
  [[nodiscard]] std::span<const std::uint8_t> data() const noexcept {
    return {upload_.data(), direction_ == SdoDirection::kUpload ? transferred_ : 0};
  }
  //! True when the device indicated the upload size (false: expedited with 4 bytes assumed,
  //! or segmented without size).
  [[nodiscard]] bool size_indicated() const noexcept { return size_indicated_; }
  //! Size the device indicated (segmented upload), or the download size [bytes].
  [[nodiscard]] std::size_t indicated_size() const noexcept { return indicated_; }
  //! Segments completed in this transfer.
  [[nodiscard]] std::uint32_t segments() const noexcept { return segments_; }
  //! True for a segmented transfer (false: expedited; undefined before the initiate phase ends
  //! for an upload).
  [[nodiscard]] bool segmented() const noexcept { return segmented_; }

  [[nodiscard]] std::uint8_t node() const noexcept { return node_; }
  [[nodiscard]] std::size_t iface() const noexcept { return iface_; }
  [[nodiscard]] SdoDirection direction() const noexcept { return direction_; }
  [[nodiscard]] std::uint16_t index() const noexcept { return index_; }
  [[nodiscard]] std::uint8_t subindex() const noexcept { return sub_; }
  //! Timeout of each request [ns].
  [[nodiscard]] std::int64_t timeout_ns() const noexcept { return timeout_ns_; }
  //! When the current request times out [ns]; kSdoNoDeadline until armed or when not waiting.
  [[nodiscard]] std::int64_t deadline_ns() const noexcept;
  //! Frames on the response id that no transfer could take (late, while idle, ...).
  [[nodiscard]] std::uint64_t ignored_frames() const noexcept { return ignored_; }
  //! True while a request or an abort waits for the bus to accept it.
  [[nodiscard]] bool tx_pending() const noexcept { return tx_pending_; }

  //! One-line description for messages (allocates; configure time), e.g.
  //! "node 3: SDO upload 0x6061:00 timed out after 100 ms (no response)".
  [[nodiscard]] std::string describe() const;

 private:
  enum class Phase : std::uint8_t {
    kIdle,
    kUploadInitiate,
    kUploadSegment,
    kDownloadInitiate,
    kDownloadSegment,
    kDone,
    kAborted,
    kTimedOut,
  };

  void begin(SdoDirection dir, std::uint16_t index, std::uint8_t sub, std::int64_t now_ns,
             std::int64_t timeout_ns) noexcept;
  void emit(const CanFrame& f) noexcept;     // send now or leave pending
  void request(const CanFrame& f) noexcept;  // emit and re-arm the deadline
  void fail(SdoError e, std::uint32_t code, std::uint32_t expected,
            std::uint32_t found) noexcept;  // send abort, kAborted
  void send_download_segment() noexcept;
  void on_upload_initiate(const CanFrame& f) noexcept;
  void on_upload_segment(const CanFrame& f) noexcept;
  void on_download_initiate(const CanFrame& f) noexcept;
  void on_download_segment(const CanFrame& f) noexcept;
  [[nodiscard]] bool multiplexer_matches(const CanFrame& f) noexcept;

  CanBus* bus_;
  std::size_t iface_;
  std::uint8_t node_;

  Phase phase_ = Phase::kIdle;
  Phase failed_in_ = Phase::kIdle;  //!< phase in which the transfer failed
  SdoDirection direction_ = SdoDirection::kUpload;
  std::uint16_t index_ = 0;
  std::uint8_t sub_ = 0;
  std::span<std::uint8_t> upload_;          //!< caller's upload buffer
  std::span<const std::uint8_t> download_;  //!< caller's download data
  std::size_t transferred_ = 0;             //!< bytes moved [bytes]
  std::size_t indicated_ = 0;               //!< size indicated / to download [bytes]
  bool size_indicated_ = false;
  bool segmented_ = false;
  bool toggle_ = false;         //!< toggle bit of the current segment
  bool last_segment_ = false;   //!< download: the segment sent had c = 1
  std::uint32_t segments_ = 0;  //!< segments completed

  std::int64_t timeout_ns_ = kSdoDefaultTimeoutNs;  //!< per request [ns]
  std::int64_t deadline_ns_ = kSdoNoDeadline;       //!< current request's deadline [ns]
  bool deadline_armed_ = false;

  CanFrame pending_{};  //!< request or abort the bus refused
  bool tx_pending_ = false;

  SdoError error_ = SdoError::kNone;
  std::uint32_t abort_code_ = 0;
  std::uint32_t expected_ = 0;
  std::uint32_t found_ = 0;
  std::uint64_t ignored_ = 0;
};

}  // namespace ilcan::drivers::canopen
