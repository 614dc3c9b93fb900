// SDO server of an emulated device (CiA 301 §7.2.4): expedited and segmented upload and
// download, toggle check, abort codes, and a timeout on a stalled segmented transfer.
//
// One transfer at a time (one SDO channel). A new initiate request drops the transfer in
// progress; a client abort ends it silently. Block transfer is not implemented: its command
// specifiers abort with 0x05040001.
//
// Abort codes (canopen.hpp names):
//   no object 0x06020000, no subindex 0x06090011, read-only 0x06010002, write-only 0x06010001,
//   too long 0x06070012, too short 0x06070013, segmented length differs from the size
//   indicated 0x06070010, value above/below the limits 0x06090031/0x06090032, toggle
//   0x05030000, unknown or out-of-sequence command 0x05040001, timeout 0x05040000, and any
//   code the SdoWriter returns (value range 0x06090030, mapping 0x06040041/2, device state ...).
//
// All calls noexcept and allocation-free (the transfer buffer is a member array).
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>

#include "ilcan/sim/object_dictionary.hpp"

namespace ilcan::sim {

//! An 8-byte SDO payload (every SDO frame is 8 bytes long).
using SdoPayload = std::array<std::uint8_t, 8>;

//! Where the server sends a download: checks it and stores it (or refuses with an abort code).
class SdoWriter {
 public:
  virtual ~SdoWriter() = default;
  //! 0 when value was stored in object id, else the SDO abort code. Access rights are checked
  //! before this is called; limits and semantics are the writer's to check.
  virtual std::uint32_t sdo_write(ObjectId id, std::span<const std::uint8_t> value) noexcept = 0;
};

//! Counters of one server.
struct SdoServerStats {
  std::uint64_t requests = 0;         //!< requests handled (ignored frames not counted)
  std::uint64_t aborts_sent = 0;      //!< abort responses (timeouts included)
  std::uint64_t aborts_received = 0;  //!< client aborts
  std::uint64_t timeouts = 0;         //!< stalled segmented transfers aborted
};

//! The server state machine; the device moves frames to and from it.
class SdoServer {
 public:
  //! timeout_ns: longest pause between two requests of a segmented transfer [ns].
  SdoServer(const ObjectDictionary& od, SdoWriter& writer, std::int64_t timeout_ns) noexcept
      : od_(&od), writer_(&writer), timeout_ns_(timeout_ns) {}

  //! Handles one request (8 bytes). Returns true and fills response when one is due.
  [[nodiscard]] bool on_request(std::span<const std::uint8_t, 8> request, std::int64_t now_ns,
                                SdoPayload& response) noexcept;
  //! Aborts a stalled transfer (0x05040000) once now_ns passes its deadline; true and fills
  //! response then.
  [[nodiscard]] bool on_timer(std::int64_t now_ns, SdoPayload& response) noexcept;
  //! When on_timer next has something to do [ns]; INT64_MAX when no transfer is in progress.
  [[nodiscard]] std::int64_t deadline_ns() const noexcept;
  //! True while a segmented transfer is in progress.
  [[nodiscard]] bool busy() const noexcept { return mode_ != Mode::kIdle; }
  //! Drops any transfer silently (NMT reset, entering stopped).
  void reset() noexcept { mode_ = Mode::kIdle; }
  [[nodiscard]] const SdoServerStats& stats() const noexcept { return stats_; }

 private:
  enum class Mode : std::uint8_t { kIdle, kDownload, kUpload };
  bool abort(std::uint16_t index, std::uint8_t sub, std::uint32_t code, SdoPayload& r) noexcept;
  bool initiate_download(std::span<const std::uint8_t, 8> q, std::int64_t now,
                         SdoPayload& r) noexcept;
  bool download_segment(std::span<const std::uint8_t, 8> q, std::int64_t now,
                        SdoPayload& r) noexcept;
  bool initiate_upload(std::span<const std::uint8_t, 8> q, std::int64_t now,
                       SdoPayload& r) noexcept;
  bool upload_segment(std::span<const std::uint8_t, 8> q, std::int64_t now, SdoPayload& r) noexcept;

  const ObjectDictionary* od_;
  SdoWriter* writer_;
  std::int64_t timeout_ns_;  //!< [ns]
  Mode mode_ = Mode::kIdle;
  ObjectId id_ = kNoObject;       //!< object of the transfer in progress
  std::uint16_t index_ = 0;       //!< its index
  std::uint8_t sub_ = 0;          //!< its subindex
  std::uint8_t toggle_ = 0;       //!< toggle bit expected next (0/1)
  bool size_known_ = false;       //!< download: the client indicated the size
  std::size_t size_ = 0;          //!< download: size indicated; upload: size [bytes]
  std::size_t done_ = 0;          //!< bytes received or sent so far [bytes]
  std::int64_t deadline_ns_ = 0;  //!< abort when no request by then [ns]
  std::array<std::uint8_t, ObjectDictionary::kMaxObjectSize> buffer_{};  //!< transfer data
  SdoServerStats stats_{};
};

}  // namespace ilcan::sim
