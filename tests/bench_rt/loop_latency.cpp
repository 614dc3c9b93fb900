// Wake-up latency of the controller's loop: rt::PeriodicTimer on rt::MonotonicClock (absolute
// clock_nanosleep on CLOCK_MONOTONIC) at a fixed interval, optionally with SCHED_FIFO and
// mlockall, like cyclictest -m -p<prio> -i<interval> -l<loops>. Prints min/p50/p99/p99.9/max
// of woke − deadline [µs] and the overruns; scripts/latency.sh prints it beside cyclictest.
//   ilcan_loop_latency [-l loops] [-i interval_us] [-p priority] [-m]
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "ilcan/rt/clock.hpp"
#include "ilcan/rt/rt_setup.hpp"

int main(int argc, char** argv) {
  long loops = 10000;
  long interval_us = 1000;
  int priority = 0;
  bool mlock = false;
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
    } else {
      std::fprintf(stderr, "usage: %s [-l loops] [-i interval_us] [-p priority] [-m]\n", argv[0]);
      return 2;
    }
  }
  if (loops <= 0 || interval_us <= 0) {
    std::fprintf(stderr, "loops and interval must be > 0\n");
    return 2;
  }
  std::vector<std::int64_t> lat(static_cast<std::size_t>(loops));
  if (mlock) {
    const auto r = ilcan::rt::lock_memory();
    std::fprintf(stderr, "mlockall: %s\n", r.message.c_str());
    const auto s = ilcan::rt::prefault_stack(64 * 1024);
    if (!s.ok) std::fprintf(stderr, "prefault stack: %s\n", s.message.c_str());
  }
  if (priority > 0) {
    const auto r = ilcan::rt::set_sched_fifo(priority);
    std::fprintf(stderr, "SCHED_FIFO %d: %s\n", priority, r.message.c_str());
  }
  ilcan::rt::MonotonicClock clock;
  const std::int64_t period = interval_us * 1000;
  ilcan::rt::PeriodicTimer timer(clock, period, clock.now_ns() + period);
  std::uint64_t late = 0;
  for (auto& l : lat) {
    const ilcan::rt::Tick t = timer.wait();
    l = t.latency_ns;
    late += t.status == ilcan::rt::SleepStatus::kLate ? 1 : 0;
  }
  std::sort(lat.begin(), lat.end());
  auto us = [&](double p) {
    const auto i =
        std::min(lat.size() - 1, static_cast<std::size_t>(p * static_cast<double>(lat.size())));
    return static_cast<double>(lat[i]) * 1e-3;
  };
  std::printf(
      "ilcan_loop_latency: %ld loops at %ld us: min %.1f p50 %.1f p99 %.1f p99.9 %.1f "
      "max %.1f us, %llu late, %llu grid points skipped\n",
      loops, interval_us, us(0.0), us(0.5), us(0.99), us(0.999),
      static_cast<double>(lat.back()) * 1e-3, static_cast<unsigned long long>(late),
      static_cast<unsigned long long>(timer.skipped_total()));
  return 0;
}
