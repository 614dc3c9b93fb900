// RT setup helpers report success or why not, and never crash. Privileged outcomes depend on
// the machine, so the "no privilege" paths run in a forked child that drops its privileges
// first (as root: setuid(nobody); RLIMIT_MEMLOCK and RLIMIT_RTPRIO set to 0).
#include "ilcan/rt/rt_setup.hpp"

#include <gtest/gtest.h>
#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cstdio>
#include <cstring>
#include <string>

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

}  // namespace
