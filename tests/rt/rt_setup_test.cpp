// RT setup helpers report success or why not, and never crash. Privileged outcomes depend on
// the machine, so the "no privilege" paths run in a forked child that drops its privileges
// first (as root: setuid(nobody); RLIMIT_MEMLOCK and RLIMIT_RTPRIO set to 0).
#include "ilcan/rt/rt_setup.hpp"

#include <fcntl.h>
#include <gtest/gtest.h>
#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>
#include <sys/prctl.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>
#include <utility>

using namespace ilcan::rt;

namespace {

//! Runs fn in a child without privileges; returns its SetupResult (ok, status, message).
template <typename Fn>
SetupResult unprivileged(Fn fn) {
  int fds[2];
  if (::pipe(fds) != 0) return {false, SetupStatus::kFailed, "test: pipe failed"};
  const pid_t child = ::fork();
  if (child == 0) {
    ::close(fds[0]);
    const rlimit zero{0, 0};
    ::setrlimit(RLIMIT_MEMLOCK, &zero);
    ::setrlimit(RLIMIT_RTPRIO, &zero);
    if (::geteuid() == 0) {
      if (::setgid(65534) != 0 || ::setuid(65534) != 0) ::_exit(90);
    }
    const SetupResult r = fn();
    const std::string line = std::to_string(static_cast<int>(r.ok)) + " " +
                             std::to_string(static_cast<int>(r.status)) + " " + r.message;
    if (::write(fds[1], line.data(), line.size()) < 0) ::_exit(91);
    ::_exit(0);
  }
  ::close(fds[1]);
  std::string text;
  std::array<char, 512> buf{};
  for (ssize_t n; (n = ::read(fds[0], buf.data(), buf.size())) > 0;)
    text.append(buf.data(), static_cast<std::size_t>(n));
  ::close(fds[0]);
  int status = 0;
  ::waitpid(child, &status, 0);
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0 || text.size() < 4)
    return {false, SetupStatus::kFailed, "test: child failed: " + text};
  SetupResult r;
  r.ok = text[0] == '1';
  r.status = static_cast<SetupStatus>(text[2] - '0');
  r.message = text.substr(4);
  return r;
}

TEST(RtSetup, SchedFifoWithoutPrivilegeIsAWarningNotACrash) {
  const SetupResult r = unprivileged([] { return set_sched_fifo(80); });
  EXPECT_FALSE(r.ok);
  EXPECT_EQ(r.status, SetupStatus::kNoPrivilege) << r.message;
  EXPECT_TRUE(r.warning());
  EXPECT_NE(r.message.find("SCHED_FIFO priority 80 refused (Operation not permitted): needs "
                           "CAP_SYS_NICE or root; continuing without real-time priority"),
            std::string::npos)
      << r.message;
}

// ASan and TSan intercept mlockall as a no-op that returns 0.
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
constexpr bool kMlockIntercepted = true;
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer)
constexpr bool kMlockIntercepted = true;
#else
constexpr bool kMlockIntercepted = false;
#endif
#else
constexpr bool kMlockIntercepted = false;
#endif

TEST(RtSetup, LockMemoryWithoutPrivilegeIsAWarningNotACrash) {
  const SetupResult r = unprivileged([] { return lock_memory(); });
  EXPECT_FALSE(r.ok);
  EXPECT_TRUE(r.warning()) << r.message;
  if (kMlockIntercepted) {
    EXPECT_EQ(r.status, SetupStatus::kUnsupported) << r.message;
    EXPECT_NE(r.message.find("returned success but VmLck is 0 kB"), std::string::npos) << r.message;
  } else {
    EXPECT_EQ(r.status, SetupStatus::kNoPrivilege) << r.message;
    EXPECT_NE(r.message.find("mlockall(MCL_CURRENT|MCL_FUTURE) failed (Operation not permitted): "
                             "needs CAP_IPC_LOCK or root"),
              std::string::npos)
        << r.message;
  }
  EXPECT_NE(r.message.find("continuing with pageable memory"), std::string::npos) << r.message;
}

TEST(RtSetup, SchedFifoPriorityOutOfRangeIsRefusedWithTheRange) {
  for (const int p : {0, -3, 100}) {
    const SetupResult r = set_sched_fifo(p);
    EXPECT_FALSE(r.ok);
    EXPECT_EQ(r.status, SetupStatus::kInvalidArgument);
    EXPECT_NE(r.message.find("expected a priority 1..99"), std::string::npos) << r.message;
  }
}

TEST(RtSetup, SchedFifoHereEitherWorksOrSaysWhy) {
  // Run in a child so a granted real-time priority never leaks into the test process.
  const SetupResult r = [] {
    int fds[2];
    if (::pipe(fds) != 0) return SetupResult{};
    const pid_t child = ::fork();
    if (child == 0) {
      const SetupResult c = set_sched_fifo(1);
      const std::string line = std::to_string(static_cast<int>(c.ok)) + c.message;
      if (::write(fds[1], line.data(), line.size()) < 0) ::_exit(91);
      ::_exit(0);
    }
    ::close(fds[1]);
    std::array<char, 512> buf{};
    const ssize_t n = ::read(fds[0], buf.data(), buf.size());
    ::close(fds[0]);
    ::waitpid(child, nullptr, 0);
    SetupResult out;
    if (n > 0) {
      out.ok = buf[0] == '1';
      out.message.assign(buf.data() + 1, static_cast<std::size_t>(n - 1));
    }
    return out;
  }();
  EXPECT_FALSE(r.message.empty());
  if (r.ok) {
    EXPECT_EQ(r.message, "SCHED_FIFO priority 1 set for the calling thread");
  } else {
    EXPECT_NE(r.message.find("continuing without real-time priority"), std::string::npos)
        << r.message;
  }
  std::cout << "here: " << r.message << '\n';
}

TEST(RtSetup, CpuAffinityPinsToAnAllowedCpuAndRefusesOthers) {
  cpu_set_t before;
  ASSERT_EQ(::sched_getaffinity(0, sizeof before, &before), 0);
  int first = -1;
  for (int c = 0; c < CPU_SETSIZE && first < 0; ++c)
    if (CPU_ISSET(static_cast<std::size_t>(c), &before)) first = c;
  ASSERT_GE(first, 0);

  const SetupResult ok = set_cpu_affinity(first);
  EXPECT_TRUE(ok.ok) << ok.message;
  EXPECT_EQ(ok.message, "pinned the calling thread to CPU " + std::to_string(first));
  EXPECT_EQ(::sched_getcpu(), first);
  ASSERT_EQ(::sched_setaffinity(0, sizeof before, &before), 0);  // restore

  const SetupResult neg = set_cpu_affinity(-1);
  EXPECT_FALSE(neg.ok);
  EXPECT_EQ(neg.status, SetupStatus::kInvalidArgument);
  EXPECT_NE(neg.message.find("expected a CPU 0..1023"), std::string::npos) << neg.message;

  const SetupResult far = set_cpu_affinity(1000);  // no such CPU on this machine
  EXPECT_FALSE(far.ok);
  EXPECT_EQ(far.status, SetupStatus::kInvalidArgument);
  EXPECT_NE(far.message.find("CPU 1000 is not available to this thread (it may run on CPUs "),
            std::string::npos)
      << far.message;
  std::cout << far.message << '\n';
}

TEST(RtSetup, PrefaultStackTouchesWhatFitsAndRefusesWhatDoesNot) {
  const SetupResult ok = prefault_stack(std::size_t{256} * 1024);
  EXPECT_TRUE(ok.ok) << ok.message;
  EXPECT_EQ(ok.message, "prefault_stack(262144 bytes): 256 KiB of stack touched (64 pages)");
  EXPECT_TRUE(prefault_stack(0).ok);
  const SetupResult big = prefault_stack(std::size_t{1} << 40);  // 1 TiB
  EXPECT_FALSE(big.ok);
  EXPECT_EQ(big.status, SetupStatus::kInvalidArgument);
  EXPECT_NE(big.message.find("expected at most "), std::string::npos) << big.message;
  EXPECT_NE(big.message.find("minus a 64 KiB margin"), std::string::npos) << big.message;
  // In a thread with a small stack the limit is that thread's, not the process's.
  pthread_attr_t attr;
  ASSERT_EQ(::pthread_attr_init(&attr), 0);
  ASSERT_EQ(::pthread_attr_setstacksize(&attr, std::size_t{512} * 1024), 0);
  struct Out {
    SetupResult fits, too_big;
  } out;
  pthread_t th;
  ASSERT_EQ(::pthread_create(
                &th, &attr,
                [](void* p) -> void* {
                  auto* o = static_cast<Out*>(p);
                  o->fits = prefault_stack(std::size_t{32} * 1024);  // TSan shrinks it
                  o->too_big = prefault_stack(std::size_t{1024} * 1024);
                  return nullptr;
                },
                &out),
            0);
  ::pthread_join(th, nullptr);
  ::pthread_attr_destroy(&attr);
  EXPECT_TRUE(out.fits.ok) << out.fits.message;
  EXPECT_FALSE(out.too_big.ok);
  EXPECT_EQ(out.too_big.status, SetupStatus::kInvalidArgument) << out.too_big.message;
}

TEST(RtSetup, LockMemoryHereEitherWorksOrSaysWhy) {
  // In a child: a granted mlockall(MCL_FUTURE) would lock every later allocation of the tests.
  const pid_t child = ::fork();
  if (child == 0) {
    const SetupResult r = lock_memory();
    if (r.message.empty()) ::_exit(2);
    if (r.ok && r.message.rfind("mlockall(MCL_CURRENT|MCL_FUTURE): process memory locked", 0) != 0)
      ::_exit(3);
    if (!r.ok && !r.warning() && r.status != SetupStatus::kFailed) ::_exit(4);
    ::_exit(0);
  }
  int status = 0;
  ASSERT_EQ(::waitpid(child, &status, 0), child);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 0);
}

// Denormal arithmetic: 1e-300 * 1e-10 = 1e-310 is below DBL_MIN (2.2e-308), a subnormal; with
// FTZ the product is 0, with DAZ a subnormal operand counts as 0. In a thread of its own: the
// setting is per thread and must not leak into the test process.
struct DenormalProbe {
  bool product_subnormal_before = false;
  bool product_zero_after = false;
  bool input_read_as_zero_after = false;
  bool float_zero_after = false;
  SetupResult result;
};

DenormalProbe probe_flush_to_zero() {
  DenormalProbe p;
  std::thread th([&p] {
    volatile double a = 1e-300;
    volatile double b = 1e-10;
    const double before = a * b;
    p.product_subnormal_before = std::fpclassify(before) == FP_SUBNORMAL;
    p.result = enable_flush_to_zero();
    const double after = a * b;
    p.product_zero_after = after == 0.0;
    volatile double d = 1e-310;  // a subnormal operand, loaded from memory
    volatile double one = 1.0;
    p.input_read_as_zero_after = d * one == 0.0;
    volatile float fa = 1e-30F;
    volatile float fb = 1e-10F;
    p.float_zero_after = fa * fb == 0.0F;
  });
  th.join();
  return p;
}

TEST(RtSetup, FlushToZeroMakesADenormalProductZeroInTheCallingThreadOnly) {
  const DenormalProbe p = probe_flush_to_zero();
  EXPECT_TRUE(p.product_subnormal_before) << "1e-300 * 1e-10 should be subnormal by default";
#if defined(__x86_64__)
  ASSERT_TRUE(p.result.ok) << p.result.message;
  EXPECT_EQ(p.result.status, SetupStatus::kOk);
  EXPECT_NE(p.result.message.find("flush-to-zero: MXCSR FTZ|DAZ set for the calling thread"),
            std::string::npos)
      << p.result.message;
  EXPECT_TRUE(p.product_zero_after) << "FTZ: a denormal result must be 0";
  EXPECT_TRUE(p.input_read_as_zero_after) << "DAZ: a denormal input must count as 0";
  EXPECT_TRUE(p.float_zero_after);
#else
  EXPECT_FALSE(p.result.ok);
  EXPECT_EQ(p.result.status, SetupStatus::kUnsupported);
  EXPECT_NE(p.result.message.find("not implemented for this CPU architecture"), std::string::npos)
      << p.result.message;
#endif
  // This thread still computes the subnormal.
  volatile double a = 1e-300;
  volatile double b = 1e-10;
  EXPECT_EQ(std::fpclassify(a * b), FP_SUBNORMAL);
}

TEST(RtSetup, TimerSlackIsSetForTheCallingThread) {
  long got = -1;
  SetupResult r;
  std::thread th([&] {
    r = set_timer_slack(1);
    got = ::prctl(PR_GET_TIMERSLACK, 0, 0, 0, 0);
  });
  th.join();
  EXPECT_TRUE(r.ok) << r.message;
  EXPECT_EQ(got, 1);
  const SetupResult zero = set_timer_slack(0);
  EXPECT_FALSE(zero.ok);
  EXPECT_EQ(zero.status, SetupStatus::kInvalidArgument);
  EXPECT_NE(zero.message.find("expected at least 1 ns"), std::string::npos) << zero.message;
}

std::string temp_path(const std::string& name) {
  return (std::filesystem::temp_directory_path() /
          ("ilcan-rtsetup-" + name + "-" + std::to_string(::getpid())))
      .string();
}

bool fd_open(int fd) { return ::fcntl(fd, F_GETFD) != -1; }

TEST(RtSetup, CpuDmaLatencyHoldWritesA32BitTargetAndKeepsTheFileOpenUntilReleased) {
  const std::string path = temp_path("qos");
  { std::ofstream(path).put('x'); }  // the file exists: the hold writes over it
  int fd = -1;
  {
    CpuDmaLatencyHold hold(0, path.c_str());
    ASSERT_TRUE(hold.held()) << hold.result().message;
    EXPECT_TRUE(hold.result().ok);
    EXPECT_NE(hold.result().message.find(" = 0 us: held (fd "), std::string::npos)
        << hold.result().message;
    fd = hold.fd();
    EXPECT_TRUE(fd_open(fd));
    std::ifstream in(path, std::ios::binary);
    std::array<char, 8> bytes{};
    in.read(bytes.data(), bytes.size());
    ASSERT_EQ(in.gcount(), 4) << "expected exactly a 32-bit value";
    std::int32_t v = -1;
    std::memcpy(&v, bytes.data(), sizeof v);
    EXPECT_EQ(v, 0);
    // Moving hands the open file over; the moved-from holder releases nothing.
    CpuDmaLatencyHold moved(std::move(hold));
    EXPECT_FALSE(hold.held());  // NOLINT(bugprone-use-after-move): the state after a move
    EXPECT_EQ(moved.fd(), fd);
    EXPECT_TRUE(fd_open(fd));
  }
  EXPECT_FALSE(fd_open(fd)) << "the destructor must close the file (withdraw the request)";
  {
    CpuDmaLatencyHold hold(20, path.c_str());
    ASSERT_TRUE(hold.held()) << hold.result().message;
    hold.release();
    EXPECT_FALSE(hold.held());
    std::ifstream in(path, std::ios::binary);
    std::int32_t v = -1;
    in.read(reinterpret_cast<char*>(&v), sizeof v);
    EXPECT_EQ(v, 20);
  }
  std::remove(path.c_str());
}

TEST(RtSetup, CpuDmaLatencyHoldSaysWhyWhenTheFileIsMissingOrNotWritable) {
  const std::string missing = temp_path("no-such-qos");
  CpuDmaLatencyHold none(0, missing.c_str());
  EXPECT_FALSE(none.held());
  EXPECT_FALSE(none.result().ok);
  EXPECT_EQ(none.result().status, SetupStatus::kUnsupported);
  EXPECT_TRUE(none.result().warning());
  EXPECT_NE(none.result().message.find("cannot open (No such file or directory): missing"),
            std::string::npos)
      << none.result().message;
  EXPECT_NE(none.result().message.find("continuing with the idle states the kernel picks"),
            std::string::npos)
      << none.result().message;

  const std::string ro = temp_path("ro-qos");
  { std::ofstream(ro).put('x'); }
  ASSERT_EQ(::chmod(ro.c_str(), 0400), 0);  // and the child is not root (nobody, if we are)
  const SetupResult r = unprivileged([&ro] { return CpuDmaLatencyHold(0, ro.c_str()).result(); });
  EXPECT_FALSE(r.ok);
  EXPECT_EQ(r.status, SetupStatus::kNoPrivilege) << r.message;
  EXPECT_NE(r.message.find("cannot open (Permission denied): not writable"), std::string::npos)
      << r.message;
  std::remove(ro.c_str());

  const CpuDmaLatencyHold negative(-1, missing.c_str());
  EXPECT_FALSE(negative.held());
  EXPECT_EQ(negative.result().status, SetupStatus::kInvalidArgument);
  EXPECT_NE(negative.result().message.find("expected a target >= 0 us"), std::string::npos)
      << negative.result().message;
}

// The kernel's own device, where this machine has it: while held, reading it gives the
// aggregated request, which our 0 forces to 0.
TEST(RtSetup, CpuDmaLatencyHoldOnTheKernelsDeviceEitherHoldsZeroOrSaysWhy) {
  CpuDmaLatencyHold hold;
  std::cout << "here: " << hold.result().message << '\n';
  if (!hold.held()) {
    EXPECT_FALSE(hold.result().message.empty());
    EXPECT_NE(hold.result().message.find("continuing with the idle states the kernel picks"),
              std::string::npos)
        << hold.result().message;
    return;
  }
  const int fd = ::open(CpuDmaLatencyHold::kDefaultPath, O_RDONLY | O_CLOEXEC);
  ASSERT_GE(fd, 0);
  std::int32_t v = -1;
  const ssize_t n = ::read(fd, &v, sizeof v);
  ::close(fd);
  ASSERT_EQ(n, static_cast<ssize_t>(sizeof v));
  EXPECT_EQ(v, 0) << "the kernel's aggregated CPU latency request while we hold 0";
}

}  // namespace
