#include "ilcan/rt/rt_setup.hpp"

#include <alloca.h>
#include <fcntl.h>
#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>
#include <sys/prctl.h>
#include <sys/resource.h>
#include <unistd.h>

#if defined(__x86_64__)
#include <xmmintrin.h>
#endif

#include <cerrno>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <string>
#include <utility>

namespace ilcan::rt {
namespace {

//! strerror without the shared buffer (strerror_r, GNU or XSI flavour).
[[maybe_unused]] const char* errno_pick(int rc, const char* buf) {
  return rc == 0 ? buf : "unknown error";
}
[[maybe_unused]] const char* errno_pick(const char* msg, const char*) { return msg; }
std::string errno_text(int err) {
  char buf[128] = {};
  return errno_pick(::strerror_r(err, buf, sizeof buf), buf);
}

constexpr std::size_t kStackMargin = std::size_t{64} * 1024;  // [bytes] left for the frames above

SetupResult done(std::string message) { return {true, SetupStatus::kOk, std::move(message)}; }
SetupResult fail(SetupStatus s, std::string message) { return {false, s, std::move(message)}; }

std::string kib(std::uint64_t bytes) { return std::to_string(bytes / 1024) + " KiB"; }

std::string rlimit_text(int resource) {
  rlimit rl{};
  if (::getrlimit(resource, &rl) != 0) return "unknown";
  if (rl.rlim_cur == RLIM_INFINITY) return "unlimited";
  return kib(rl.rlim_cur);
}

constexpr std::size_t kCpus = CPU_SETSIZE;

//! "0-3,6" for a CPU set.
std::string cpu_list(const cpu_set_t& set) {
  std::string s;
  for (std::size_t c = 0; c < kCpus;) {
    if (!CPU_ISSET(c, &set)) {
      ++c;
      continue;
    }
    std::size_t e = c;
    while (e + 1 < kCpus && CPU_ISSET(e + 1, &set)) ++e;
    if (!s.empty()) s += ',';
    s += std::to_string(c);
    if (e > c) s += "-" + std::to_string(e);
    c = e + 1;
  }
  return s.empty() ? std::string("none") : s;
}

// Writes one byte per page of a `bytes` alloca below this frame. Not inlined, so the block is
// released on return and the pages stay mapped (and, after mlockall, locked).
[[gnu::noinline]] void touch_stack(std::size_t bytes, std::size_t page) {
  auto* p = static_cast<volatile unsigned char*>(alloca(bytes));
  for (std::size_t i = 0; i < bytes; i += page) p[i] = 0;
  p[bytes - 1] = 0;
}

//! VmLck of /proc/self/status [kB]; -1 when unknown.
long vm_locked_kb() {
  std::FILE* f = std::fopen("/proc/self/status", "re");
  if (f == nullptr) return -1;
  char line[256];
  long kb = -1;
  while (std::fgets(line, sizeof line, f) != nullptr)
    if (std::sscanf(line, "VmLck: %ld kB", &kb) == 1) break;
  std::fclose(f);
  return kb;
}

}  // namespace

SetupResult lock_memory() {
  if (::mlockall(MCL_CURRENT | MCL_FUTURE) == 0) {
    const long locked_kb = vm_locked_kb();
    if (locked_kb == 0) {
      return fail(SetupStatus::kUnsupported,
                  "mlockall(MCL_CURRENT|MCL_FUTURE) returned success but VmLck is 0 kB (a "
                  "sanitizer build intercepts it); continuing with pageable memory");
    }
    return done("mlockall(MCL_CURRENT|MCL_FUTURE): process memory locked" +
                (locked_kb > 0 ? " (VmLck " + std::to_string(locked_kb) + " kB)" : std::string()));
  }
  const int err = errno;
  const std::string what =
      std::string("mlockall(MCL_CURRENT|MCL_FUTURE) failed (") + errno_text(err) + "): ";
  const std::string then = "; continuing with pageable memory (page faults may add latency)";
  if (err == EPERM)
    return fail(SetupStatus::kNoPrivilege, what + "needs CAP_IPC_LOCK or root" + then);
  if (err == ENOMEM || err == EAGAIN) {
    return fail(SetupStatus::kNoPrivilege,
                what + "the process needs more than RLIMIT_MEMLOCK (ulimit -l) allows, " +
                    rlimit_text(RLIMIT_MEMLOCK) +
                    "; raise it (LimitMEMLOCK=infinity in a systemd unit, memlock in "
                    "limits.conf) or grant CAP_IPC_LOCK" +
                    then);
  }
  return fail(SetupStatus::kFailed, what + "unexpected error" + then);
}

SetupResult prefault_stack(std::size_t bytes) {
  const std::string what = "prefault_stack(" + std::to_string(bytes) + " bytes)";
  if (bytes == 0) return done(what + ": nothing to do");
  // Room below this frame in the calling thread's stack (it grows down on every Linux target).
  std::size_t room = 0;
  pthread_attr_t attr;
  if (::pthread_getattr_np(::pthread_self(), &attr) == 0) {
    void* lo = nullptr;
    std::size_t size = 0;
    if (::pthread_attr_getstack(&attr, &lo, &size) == 0) {
      volatile char here = 0;
      const auto at = reinterpret_cast<std::uintptr_t>(&here);
      const auto base = reinterpret_cast<std::uintptr_t>(lo);
      room = at > base ? static_cast<std::size_t>(at - base) : 0;
    }
    ::pthread_attr_destroy(&attr);
  }
  if (room == 0) {
    return fail(SetupStatus::kFailed, what +
                                          ": cannot find the calling thread's stack "
                                          "(pthread_getattr_np failed); not prefaulted");
  }
  if (bytes + kStackMargin > room) {
    return fail(SetupStatus::kInvalidArgument,
                what + ": expected at most " +
                    std::to_string(room > kStackMargin ? room - kStackMargin : 0) +
                    " bytes (the thread's stack has " + std::to_string(room) +
                    " bytes left below this frame, minus a 64 KiB margin; RLIMIT_STACK " +
                    rlimit_text(RLIMIT_STACK) + "); not prefaulted");
  }
  const long page = ::sysconf(_SC_PAGESIZE);
  const std::size_t p = page > 0 ? static_cast<std::size_t>(page) : 4096;
  touch_stack(bytes, p);
  return done(what + ": " + kib(bytes) + " of stack touched (" +
              std::to_string((bytes + p - 1) / p) + " pages)");
}

SetupResult set_sched_fifo(int priority) {
  const int lo = ::sched_get_priority_min(SCHED_FIFO);
  const int hi = ::sched_get_priority_max(SCHED_FIFO);
  const std::string what = "SCHED_FIFO priority " + std::to_string(priority);
  if (priority < lo || priority > hi) {
    return fail(SetupStatus::kInvalidArgument, what + ": expected a priority " +
                                                   std::to_string(lo) + ".." + std::to_string(hi) +
                                                   "; continuing without real-time priority");
  }
  sched_param sp{};
  sp.sched_priority = priority;
  const int err = ::pthread_setschedparam(::pthread_self(), SCHED_FIFO, &sp);
  if (err == 0) return done(what + " set for the calling thread");
  const std::string why = what + " refused (" + errno_text(err) + "): ";
  if (err == EPERM) {
    std::string m = why + "needs CAP_SYS_NICE or root; continuing without real-time priority";
    if (::geteuid() == 0) {
      m += " (already root: a container or cgroup without a real-time budget, "
           "cpu.rt_runtime_us, refuses it too)";
    }
    return fail(SetupStatus::kNoPrivilege, m);
  }
  return fail(SetupStatus::kFailed, why + "continuing without real-time priority");
}

SetupResult set_cpu_affinity(int cpu) {
  const std::string what = "CPU affinity " + std::to_string(cpu);
  if (cpu < 0 || cpu >= CPU_SETSIZE) {
    return fail(SetupStatus::kInvalidArgument,
                what + ": expected a CPU 0.." + std::to_string(CPU_SETSIZE - 1) + "; not pinned");
  }
  cpu_set_t allowed;
  CPU_ZERO(&allowed);
  const bool known = ::sched_getaffinity(0, sizeof allowed, &allowed) == 0;
  cpu_set_t one;
  CPU_ZERO(&one);
  CPU_SET(static_cast<std::size_t>(cpu), &one);
  const int err = ::pthread_setaffinity_np(::pthread_self(), sizeof one, &one);
  if (err == 0) return done("pinned the calling thread to CPU " + std::to_string(cpu));
  const std::string avail = known ? cpu_list(allowed) : std::string("unknown");
  if (err == EINVAL) {
    return fail(SetupStatus::kInvalidArgument,
                what + ": CPU " + std::to_string(cpu) +
                    " is not available to this thread (it may run on CPUs " + avail +
                    "); not pinned");
  }
  if (err == EPERM) {
    return fail(SetupStatus::kNoPrivilege,
                what + " refused (" + errno_text(err) +
                    "): needs CAP_SYS_NICE or root; continuing unpinned");
  }
  return fail(SetupStatus::kFailed,
              what + " failed (" + errno_text(err) + "); continuing unpinned");
}

SetupResult set_timer_slack(std::uint64_t slack_ns) {
  const std::string what = "timer slack " + std::to_string(slack_ns) + " ns";
  if (slack_ns == 0) {
    return fail(SetupStatus::kInvalidArgument,
                what +
                    ": expected at least 1 ns (0 resets the kernel's default, 50 us); "
                    "unchanged");
  }
  if (::prctl(PR_SET_TIMERSLACK, static_cast<unsigned long>(slack_ns), 0UL, 0UL, 0UL) != 0) {
    const int err = errno;
    return fail(SetupStatus::kFailed,
                what + " refused (" + errno_text(err) + "); sleeps may end up to 50 us late");
  }
  return done(what +
              " set for the calling thread (ignored by the kernel under SCHED_FIFO, "
              "whose slack is 0)");
}

SetupResult enable_flush_to_zero() {
#if defined(__x86_64__)
  // FTZ (bit 15): denormal results are 0. DAZ (bit 6): denormal inputs are read as 0.
  constexpr unsigned kFtz = 0x8000U;
  constexpr unsigned kDaz = 0x0040U;
  const unsigned before = _mm_getcsr();
  _mm_setcsr(before | kFtz | kDaz);
  const unsigned after = _mm_getcsr();
  if ((after & (kFtz | kDaz)) != (kFtz | kDaz)) {
    return fail(SetupStatus::kFailed,
                "flush-to-zero: MXCSR did not keep FTZ|DAZ; denormals "
                "stay (slow arithmetic near 0 is possible)");
  }
  char hex[16];
  std::snprintf(hex, sizeof hex, "%04X", after);
  return done(std::string("flush-to-zero: MXCSR FTZ|DAZ set for the calling thread (MXCSR ") + hex +
              "): denormal results and inputs are 0");
#else
  return fail(SetupStatus::kUnsupported,
              "flush-to-zero: not implemented for this CPU architecture (only x86-64's MXCSR); "
              "denormals stay (slow arithmetic near 0 is possible)");
#endif
}

CpuDmaLatencyHold::CpuDmaLatencyHold(std::int32_t target_us, const char* path) {
  const std::string what = std::string(path) + " = " + std::to_string(target_us) + " us";
  const std::string then =
      "; continuing with the idle states the kernel picks (their exit "
      "latency adds to wake-ups)";
  if (target_us < 0) {
    result_ = fail(SetupStatus::kInvalidArgument,
                   what + ": expected a target >= 0 us; nothing requested");
    return;
  }
  const int fd = ::open(path, O_WRONLY | O_CLOEXEC);
  if (fd < 0) {
    const int err = errno;
    const std::string why = what + ": cannot open (" + errno_text(err) + "): ";
    if (err == ENOENT || err == ENODEV || err == ENXIO) {
      result_ = fail(SetupStatus::kUnsupported,
                     why +
                         "missing (a kernel without CPU idle PM QoS, or a container "
                         "without the device)" +
                         then);
    } else if (err == EACCES || err == EPERM || err == EROFS) {
      result_ = fail(SetupStatus::kNoPrivilege,
                     why +
                         "not writable (root-only by default: run as root or give the "
                         "controller's user write access, e.g. a udev rule)" +
                         then);
    } else {
      result_ = fail(SetupStatus::kFailed, why + "unexpected error" + then);
    }
    return;
  }
  // The kernel takes a binary s32 (4 bytes) or a hex string; binary, like cyclictest.
  const std::int32_t value = target_us;
  const ssize_t n = ::write(fd, &value, sizeof value);
  if (n != static_cast<ssize_t>(sizeof value)) {
    const int err = n < 0 ? errno : EIO;
    ::close(fd);
    result_ =
        fail(err == EACCES || err == EPERM ? SetupStatus::kNoPrivilege : SetupStatus::kFailed,
             what + ": write of the 32-bit target failed (" +
                 (n < 0 ? errno_text(err) : "short write of " + std::to_string(n) + " bytes") +
                 ")" + then);
    return;
  }
  fd_ = fd;
  result_ = done(what + ": held (fd " + std::to_string(fd) +
                 " open until released; the kernel withdraws the request on close)");
}

CpuDmaLatencyHold::~CpuDmaLatencyHold() { release(); }

CpuDmaLatencyHold::CpuDmaLatencyHold(CpuDmaLatencyHold&& other) noexcept
    : fd_(std::exchange(other.fd_, -1)), result_(std::move(other.result_)) {}

CpuDmaLatencyHold& CpuDmaLatencyHold::operator=(CpuDmaLatencyHold&& other) noexcept {
  if (this != &other) {
    release();
    fd_ = std::exchange(other.fd_, -1);
    result_ = std::move(other.result_);
  }
  return *this;
}

void CpuDmaLatencyHold::release() noexcept {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
}

}  // namespace ilcan::rt
