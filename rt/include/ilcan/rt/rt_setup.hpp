// Real-time setup of the calling process/thread, done once at activate (Real-time controller
// issue): lock memory, prefault the stack, SCHED_FIFO, CPU affinity, timer slack, denormals
// flushed to zero, the CPU's idle-state latency held at 0. Each step reports success
// or why not; missing privilege is a warning the caller prints and continues past, never a
// crash or an exception. Not for the cyclic path (the messages allocate).
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

namespace ilcan::rt {

//! How a setup step ended.
enum class SetupStatus : std::uint8_t {
  kOk = 0,           //!< done
  kNoPrivilege,      //!< refused for lack of privilege or limit: warn and continue without it
  kUnsupported,      //!< this environment cannot do it (e.g. a sanitizer build): warn, continue
  kInvalidArgument,  //!< the request itself is wrong (priority or CPU out of range, too big)
  kFailed,           //!< any other error
};

//! The outcome of one setup step.
struct SetupResult {
  bool ok = false;                            //!< the step took effect
  SetupStatus status = SetupStatus::kFailed;  //!< why not, when !ok
  std::string message;                        //!< what was done, or why not and what follows
  //! Not done, but the controller can run without it (with worse timing).
  [[nodiscard]] bool warning() const noexcept {
    return status == SetupStatus::kNoPrivilege || status == SetupStatus::kUnsupported;
  }
};

//! mlockall(MCL_CURRENT | MCL_FUTURE): no page of the process is paged out, and future
//! allocations are locked as they are made. Needs CAP_IPC_LOCK or a large enough
//! RLIMIT_MEMLOCK; otherwise kNoPrivilege with the limit in the message. Success is checked
//! against VmLck of /proc/self/status: ASan/TSan builds intercept mlockall as a no-op that
//! returns 0, which is reported as kUnsupported. With a finite RLIMIT_MEMLOCK, MCL_FUTURE makes
//! later allocations beyond it fail: allocate everything (configure) before.
[[nodiscard]] SetupResult lock_memory();

//! Touches `bytes` of the calling thread's stack below the current frame, one write per page,
//! so the loop never takes a page fault on its stack (call it after lock_memory(), in the
//! thread that runs the loop). kInvalidArgument when that would not fit in the thread's stack
//! (minus a 64 KiB margin).
[[nodiscard]] SetupResult prefault_stack(std::size_t bytes);

//! SCHED_FIFO at `priority` (1..99 on Linux) for the calling thread. Without CAP_SYS_NICE (or
//! an RLIMIT_RTPRIO allowing it): kNoPrivilege, "needs CAP_SYS_NICE or root; continuing
//! without real-time priority".
[[nodiscard]] SetupResult set_sched_fifo(int priority);

//! Pins the calling thread to CPU `cpu`. kInvalidArgument when the CPU is out of range or not
//! in the set this process may use (the message lists that set).
[[nodiscard]] SetupResult set_cpu_affinity(int cpu);

//! Timer slack of the calling thread [ns] (prctl(PR_SET_TIMERSLACK)): how late the kernel may
//! let a SCHED_OTHER thread's sleep expire so it can batch wake-ups (default 50 000 ns). The
//! kernel ignores it for SCHED_FIFO/RR threads (their slack is 0), so it matters only when
//! set_sched_fifo() was refused. slack_ns 0 would mean "back to the default" to the kernel:
//! kInvalidArgument; use 1.
[[nodiscard]] SetupResult set_timer_slack(std::uint64_t slack_ns);

//! Flush-to-zero and denormals-are-zero for the calling thread's SSE/AVX arithmetic (MXCSR
//! FTZ|DAZ on x86-64): a denormal result becomes 0 and a denormal input counts as 0, so a PID
//! state or filter decaying towards 0 never drops into the slow (≈ 100-cycle) microcode path.
//! Threads created afterwards by this thread inherit it; x87 (long double) is not affected.
//! Elsewhere: kUnsupported ("not implemented for this CPU architecture"), nothing changed.
[[nodiscard]] SetupResult enable_flush_to_zero();

//! Holds a CPU wake-up latency request through /dev/cpu_dma_latency (PM QoS), as cyclictest
//! does: while the file stays open, the kernel keeps every CPU out of idle states whose exit
//! latency exceeds target_us (0: no deep C-state at all; in a VM, the guest's idle driver
//! polls instead of halting). Closing the file (the destructor) withdraws the request. Move-only.
//!
//! result() says what happened: kOk (held), kUnsupported (no such file: a kernel without
//! CPU idle PM QoS, or a container without the device), kNoPrivilege (not writable: it is
//! root-only 0600 by default), kFailed (any other error). A failed hold is a warning: the loop
//! runs, with idle-exit latency added to its wake-ups. Configure time (the message allocates).
class CpuDmaLatencyHold {
 public:
  //! The kernel's device.
  static constexpr const char* kDefaultPath = "/dev/cpu_dma_latency";

  //! Opens path and writes target_us as a binary 32-bit integer [µs] (≥ 0; a negative target is
  //! kInvalidArgument and nothing is opened). path is for tests; deployment uses the default.
  explicit CpuDmaLatencyHold(std::int32_t target_us = 0, const char* path = kDefaultPath);
  ~CpuDmaLatencyHold();
  CpuDmaLatencyHold(CpuDmaLatencyHold&& other) noexcept;
  CpuDmaLatencyHold& operator=(CpuDmaLatencyHold&& other) noexcept;
  CpuDmaLatencyHold(const CpuDmaLatencyHold&) = delete;
  CpuDmaLatencyHold& operator=(const CpuDmaLatencyHold&) = delete;

  //! True while the request is held (the file is open and the target was written).
  [[nodiscard]] bool held() const noexcept { return fd_ >= 0; }
  //! The open file descriptor, -1 when not held.
  [[nodiscard]] int fd() const noexcept { return fd_; }
  //! The outcome of the constructor.
  [[nodiscard]] const SetupResult& result() const noexcept { return result_; }
  //! Withdraws the request now (closes the file); idempotent.
  void release() noexcept;

 private:
  int fd_ = -1;
  SetupResult result_;
};

}  // namespace ilcan::rt
