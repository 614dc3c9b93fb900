// The controller's own trace: every frame the loop receives (its own frames come back as
// TX echoes, so the log holds both directions in bus order) goes through a lock-free
// single-producer ring to a writer that appends candump `-l` lines to a file. The loop side
// (record) never blocks, locks or allocates; a full ring is a counted drop, and drops are an
// error in the report (the offline tool refuses a trace with holes — no frame is lost
// silently). The writer is a non-real-time thread (start/stop), or, in lockstep runs with no
// second thread, drain() called between cycles.
//
// Durability: every drain pass ends with write(2) of everything it formatted (no stdio buffer
// holds lines back), and written() counts only frames the kernel has accepted. A process killed
// outright (kill -9, a crash) therefore loses only the frames still in the ring, queued since
// the last pass (at most one poll period, 5 ms by default; measured in
// tests/rt/trace_recorder_test.cpp and the README). The page cache survives the process, not a
// power cut: there is no fsync.
//
// Timestamps: t_ns of each frame plus epoch_ns (SocketCAN kernel stamps are already wall-clock:
// epoch 0; a virtual clock starts at 0, so lockstep runs add a fixed, documented epoch to get
// plausible candump times).
#pragma once

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "ilcan/drivers/can_bus.hpp"
#include "ilcan/drivers/candump_log.hpp"
#include "ilcan/rt/spsc_ring.hpp"

namespace ilcan::rt {

//! Epoch of lockstep traces: 2026-01-01T00:00:00Z [ns].
inline constexpr std::int64_t kLockstepEpochNs = 1'767'225'600'000'000'000;

class TraceRecorder {
 public:
  //! Opens path (truncating). iface_names[i] names interface i of the controller's bus.
  //! capacity: ring slots (power of two). @throws std::runtime_error / std::invalid_argument.
  TraceRecorder(const std::string& path, std::vector<std::string> iface_names,
                std::size_t capacity = 1U << 16, std::int64_t epoch_ns = 0);
  ~TraceRecorder();
  TraceRecorder(const TraceRecorder&) = delete;
  TraceRecorder& operator=(const TraceRecorder&) = delete;

  //! Loop side: queues one frame. noexcept, allocation-free; false (and counted) when full.
  bool record(const drivers::RxFrame& f) noexcept;
  //! The BusExchange frame observer that calls record() (ctx = this).
  static void observer(void* ctx, const drivers::RxFrame& f) noexcept {
    (void)static_cast<TraceRecorder*>(ctx)->record(f);
  }

  //! Writer side, same thread: formats everything queued and write(2)s it to the file before
  //! returning. @throws std::runtime_error naming the file and errno on a write error.
  void drain();
  //! Starts the writer thread (a drain pass every poll_ms).
  void start(int poll_ms = 5);
  //! Stops the thread (if started), drains the rest and closes the file. After a write error
  //! (also one the thread saw) every frame that did not reach the file is counted in dropped(),
  //! so recorded() == written() + (frames dropped after recording).
  //! @throws std::system_error (the errno, e.g. ENOSPC) on a write error.
  void close();

  [[nodiscard]] std::uint64_t recorded() const noexcept {
    return recorded_.load(std::memory_order_relaxed);
  }
  //! Frames that will never reach the file: refused by a full ring, or lost to a write error.
  [[nodiscard]] std::uint64_t dropped() const noexcept {
    return dropped_.load(std::memory_order_relaxed);
  }
  //! Frames handed to the kernel with write(2) so far (they survive a kill of the process).
  [[nodiscard]] std::uint64_t written() const noexcept {
    return written_.load(std::memory_order_acquire);
  }
  [[nodiscard]] const std::string& path() const noexcept { return path_; }

 private:
  void format_batch(std::size_t n);
  void flush_out();
  void drop_unwritten() noexcept;

  std::string path_;
  std::vector<std::string> names_;
  std::size_t width_;  //!< name column width: the widest name [characters]
  std::int64_t epoch_ns_;
  SpscRing<drivers::RxFrame> ring_;
  std::vector<drivers::RxFrame> batch_;
  int fd_ = -1;                   //!< the trace file
  std::unique_ptr<char[]> out_;   //!< formatted lines not yet written (kOutBytes)
  std::size_t out_len_ = 0;       //!< [bytes] in out_
  std::uint64_t out_frames_ = 0;  //!< frames in out_
  std::atomic<std::uint64_t> recorded_{0};
  std::atomic<std::uint64_t> dropped_{0};
  std::atomic<std::uint64_t> written_{0};
  std::atomic<bool> running_{false};
  std::thread thread_;
  std::string thread_error_;
  int thread_errno_ = 0;  //!< errno of the thread's write error (0: none, or not a system error)
  bool closed_ = false;
};

}  // namespace ilcan::rt
