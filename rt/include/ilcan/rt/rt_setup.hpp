// Real-time setup of the calling process/thread, done once at activate (Real-time controller
// issue): lock memory, prefault the stack, SCHED_FIFO, CPU affinity. Each step reports success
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

}  // namespace ilcan::rt
