// Wake-up latency of the controller's loop: rt::PeriodicTimer on rt::MonotonicClock (absolute
// clock_nanosleep on CLOCK_MONOTONIC) at a fixed interval, optionally with SCHED_FIFO, mlockall,
// a CPU pin and /dev/cpu_dma_latency held at 0, like cyclictest -m -p<prio> -i<interval>
// -l<loops> -a<cpu> (cyclictest holds /dev/cpu_dma_latency at 0 unless --laptop). Prints
// min/p50/p99/p99.9/max of woke − deadline [µs] and the overruns; scripts/latency.sh prints it
// beside cyclictest. -A offset_us puts the grid at full seconds of CLOCK_MONOTONIC + offset
// (cyclictest --secaligned=offset does the same), so that two loops on one CPU can be kept
// half a period apart and never wait for each other. -H file writes the latencies as
// cyclictest -h does (one "<us> <count>" row per 1 us bucket below hist_us, whole
// microseconds rounded down, then "# Histogram Overflows: N"), so a script can take both
// sides' percentiles from the same kind of histogram and pool runs.
//   ilcan_loop_latency [-l loops] [-i interval_us] [-p priority] [-m] [-c cpu] [-d]
//                      [-A offset_us] [-H file [-h hist_us]] [-S slack_ns]
// -S sets the thread's timer slack (prctl PR_SET_TIMERSLACK; SCHED_OTHER sleeps may end up to
// 50 us late by default; the kernel ignores it under SCHED_FIFO).
#include <sys/resource.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <optional>
#include <string>
#include <vector>

#include "ilcan/rt/clock.hpp"
#include "ilcan/rt/rt_setup.hpp"

int main(int argc, char** argv) {
  long loops = 10000;
  long interval_us = 1000;
  int priority = 0;
  bool mlock = false;
  int cpu = -1;
  bool dma_latency = false;
  long align_us = -1;  // no alignment: the first deadline one interval from now
  std::string hist_file;
  long hist_us = 10000;
  long slack_ns = -1;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&](long& out) {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "%s needs a value\n", a.c_str());
        std::exit(2);
      }
      out = std::strtol(argv[++i], nullptr, 10);
    };
    long p = 0;
    if (a == "-l") {
      value(loops);
    } else if (a == "-i") {
      value(interval_us);
    } else if (a == "-p") {
      value(p);
      priority = static_cast<int>(p);
    } else if (a == "-m") {
      mlock = true;
    } else if (a == "-c") {
      value(p);
      cpu = static_cast<int>(p);
    } else if (a == "-d") {
      dma_latency = true;
    } else if (a == "-A") {
      value(align_us);
    } else if (a == "-H" && i + 1 < argc) {
      hist_file = argv[++i];
    } else if (a == "-h") {
      value(hist_us);
    } else if (a == "-S") {
      value(slack_ns);
    } else {
      std::fprintf(stderr,
                   "usage: %s [-l loops] [-i interval_us] [-p priority] [-m] [-c cpu] [-d] "
                   "[-A offset_us] [-H file [-h hist_us]] [-S slack_ns]\n",
                   argv[0]);
      return 2;
    }
  }
  if (loops <= 0 || interval_us <= 0 || hist_us <= 0) {
    std::fprintf(stderr, "loops, interval and histogram size must be > 0\n");
    return 2;
  }
  std::vector<std::int64_t> lat(static_cast<std::size_t>(loops));
  if (mlock) {
    const auto r = ilcan::rt::lock_memory();
    std::fprintf(stderr, "mlockall: %s\n", r.message.c_str());
    const auto s = ilcan::rt::prefault_stack(64 * 1024);
    if (!s.ok) std::fprintf(stderr, "prefault stack: %s\n", s.message.c_str());
  }
  std::optional<ilcan::rt::CpuDmaLatencyHold> qos;  // held until main returns
  if (dma_latency) {
    qos.emplace(0);
    std::fprintf(stderr, "cpu_dma_latency: %s\n", qos->result().message.c_str());
  }
  if (cpu >= 0) {
    const auto r = ilcan::rt::set_cpu_affinity(cpu);
    std::fprintf(stderr, "affinity: %s\n", r.message.c_str());
  }
  if (slack_ns >= 0) {
    const auto r = ilcan::rt::set_timer_slack(static_cast<std::uint64_t>(slack_ns));
    std::fprintf(stderr, "timer slack: %s\n", r.message.c_str());
  }
  if (priority > 0) {
    const auto r = ilcan::rt::set_sched_fifo(priority);
    std::fprintf(stderr, "SCHED_FIFO %d: %s\n", priority, r.message.c_str());
  }
  ilcan::rt::MonotonicClock clock;
  const std::int64_t period = interval_us * 1000;
  std::int64_t first = clock.now_ns() + period;
  if (align_us >= 0) {
    // The next full second at least 100 ms away, + the offset (cyclictest --secaligned).
    constexpr std::int64_t kS = 1'000'000'000;
    const std::int64_t now = clock.now_ns();
    first = (now / kS + (now % kS > 900'000'000 ? 2 : 1)) * kS + align_us * 1000;
  }
  ilcan::rt::PeriodicTimer timer(clock, period, first);
  std::uint64_t late = 0;
  rusage before{};
  (void)::getrusage(RUSAGE_THREAD, &before);
  for (auto& l : lat) {
    const ilcan::rt::Tick t = timer.wait();
    l = t.latency_ns;
    late += t.status == ilcan::rt::SleepStatus::kLate ? 1 : 0;
  }
  rusage after{};
  (void)::getrusage(RUSAGE_THREAD, &after);
  if (!hist_file.empty()) {
    std::vector<std::uint64_t> bins(static_cast<std::size_t>(hist_us), 0);
    std::uint64_t overflows = 0;
    for (const std::int64_t l : lat) {
      const std::int64_t b = l < 0 ? 0 : l / 1000;  // [us], rounded down like cyclictest
      if (b < hist_us) {
        ++bins[static_cast<std::size_t>(b)];
      } else {
        ++overflows;
      }
    }
    std::FILE* f = std::fopen(hist_file.c_str(), "w");
    if (f == nullptr) {
      std::fprintf(stderr, "cannot write %s: %s\n", hist_file.c_str(), std::strerror(errno));
      return 1;
    }
    for (std::size_t b = 0; b < bins.size(); ++b)
      std::fprintf(f, "%06zu %06llu\n", b, static_cast<unsigned long long>(bins[b]));
    std::fprintf(f, "# Histogram Overflows: %05llu\n", static_cast<unsigned long long>(overflows));
    std::fclose(f);
  }
  std::sort(lat.begin(), lat.end());
  auto us = [&](double p) {
    const auto i =
        std::min(lat.size() - 1, static_cast<std::size_t>(p * static_cast<double>(lat.size())));
    return static_cast<double>(lat[i]) * 1e-3;
  };
  std::printf(
      "ilcan_loop_latency: %ld loops at %ld us: min %.1f p50 %.1f p99 %.1f p99.9 %.1f "
      "max %.1f us, %llu late, %llu grid points skipped; in the loop %ld minor + %ld major page "
      "faults, %ld involuntary context switches\n",
      loops, interval_us, us(0.0), us(0.5), us(0.99), us(0.999),
      static_cast<double>(lat.back()) * 1e-3, static_cast<unsigned long long>(late),
      static_cast<unsigned long long>(timer.skipped_total()), after.ru_minflt - before.ru_minflt,
      after.ru_majflt - before.ru_majflt, after.ru_nivcsw - before.ru_nivcsw);
  return 0;
}
