// candump log reader/writer throughput (Google Benchmark), on a generated 1 M-frame log shaped
// like an ilcan robot's trace (see scripts/gen_candump.py): two classic buses with CiA 402
// drives, an FD bus with the IMU, some 29-bit, remote and error frames, rare DROPCOUNT lines.
//
// The frames/s counters are per CPU second of the process (user + system: the page faults of
// the entries array count), which is the one-core figure also on a shared machine.
//
//   ilcan_candump_bench [benchmark flags]         the benchmarks
//   ilcan_candump_bench --read FILE [--repeat N]  read a file N times with read_candump_file and
//                                                 print frames and frames/s
//                                                 (scripts/bench-reader.sh)
#include <benchmark/benchmark.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <random>
#include <string>
#include <vector>

#include "ilcan/drivers/candump_log.hpp"

namespace {

using ilcan::drivers::CandumpLog;
using ilcan::drivers::CanFrame;
using ilcan::drivers::LogDirection;
using ilcan::drivers::LogEntry;

//! A deterministic trace of `frames` frame lines at a 1 kHz control period.
CandumpLog make_trace(std::size_t frames, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  auto below = [&](std::uint64_t n) { return rng() % n; };
  CandumpLog log;
  log.interfaces = {"can0", "can1", "canfd0"};
  log.iface_width = 6;
  log.entries.reserve(frames + frames / 1000);
  std::size_t written = 0;
  std::uint32_t total_drops = 0;
  std::vector<LogEntry> cycle;
  auto data_frame = [&](std::uint32_t id, std::size_t len, bool ext) {
    CanFrame f;
    f.id = id;
    f.flags = ext ? ilcan::drivers::kExtended : 0;
    f.len = static_cast<std::uint8_t>(len);
    for (std::size_t i = 0; i < len; ++i) f.data[i] = static_cast<std::uint8_t>(rng());
    return f;
  };
  for (std::uint64_t c = 0; written < frames; ++c) {
    const std::int64_t t0 = 1'700'000'000'000'000'000LL + static_cast<std::int64_t>(c) * 1'000'000;
    cycle.clear();
    for (std::uint16_t bus = 0; bus < 2; ++bus) {
      std::int64_t t = t0 + static_cast<std::int64_t>(2'000 + below(18'000));
      auto add = [&](const CanFrame& f, bool tx) {
        cycle.push_back(
            LogEntry::frame_entry(f, t, bus, tx ? LogDirection::kTx : LogDirection::kRx));
        t += static_cast<std::int64_t>(110'000 + below(25'000));
      };
      add(data_frame(0x080, 0, false), true);  // SYNC
      for (std::uint32_t n = 1; n <= 3; ++n) add(data_frame(0x200 + n, 8, false), true);
      for (std::uint32_t n = 1; n <= 3; ++n) add(data_frame(0x180 + n, 8, false), false);
      if (c % 100 == 0)
        for (std::uint32_t n = 1; n <= 3; ++n) add(data_frame(0x700 + n, 1, false), false);
      if (below(100) == 0) {
        add(data_frame(0x601, 8, false), true);
        add(data_frame(0x581, 8, false), false);
      }
      if (below(20) == 0) {
        add(data_frame(0x18FF0023 | static_cast<std::uint32_t>(below(256)) << 8U, below(9), true),
            false);
      }
      if (below(500) == 0) {
        CanFrame r = data_frame(0x701, 0, false);
        r.flags = ilcan::drivers::kRemote;
        r.len = static_cast<std::uint8_t>(1 + below(8));
        add(r, true);
      }
      if (below(2000) == 0) {
        CanFrame e = data_frame(0x080, 8, false);
        e.flags = ilcan::drivers::kError;
        add(e, false);
      }
    }
    CanFrame imu = data_frame(0x0CF00401, 32, true);
    imu.flags |= ilcan::drivers::kFd;
    imu.fd_flags = ilcan::drivers::kBrs;
    cycle.push_back(
        LogEntry::frame_entry(imu, t0 + 300'000 + static_cast<std::int64_t>(below(100'000)), 2));
    if (below(10) == 0) {
      CanFrame st = data_frame(0x0A1, 12, false);
      st.flags |= ilcan::drivers::kFd;
      cycle.push_back(LogEntry::frame_entry(st, t0 + 450'000, 2));
    }
    std::sort(cycle.begin(), cycle.end(),
              [](const LogEntry& a, const LogEntry& b) { return a.t_ns() < b.t_ns(); });
    if (below(5000) == 0) {
      const auto lost = static_cast<std::uint32_t>(1 + below(40));
      total_drops += lost;
      log.entries.push_back(
          LogEntry::drop_entry(lost, total_drops, static_cast<std::uint16_t>(below(3))));
    }
    for (const LogEntry& e : cycle) {
      if (written == frames) break;
      log.entries.push_back(e);
      ++written;
    }
  }
  // The reader gives DROPCOUNT lines the next frame's timestamp; do the same so that the
  // parsed log equals this one.
  for (std::size_t i = log.entries.size(); i-- > 0;) {
    if (log.entries[i].kind == LogEntry::Kind::kDropCount && i + 1 < log.entries.size()) {
      log.entries[i].sec = log.entries[i + 1].sec;
      log.entries[i].nsec = log.entries[i + 1].nsec;
    }
  }
  return log;
}

struct Trace {
  CandumpLog log;
  std::string text;
  std::size_t frames = 0;
};

const Trace& trace() {
  static const Trace t = [] {
    Trace tr;
    tr.log = make_trace(1'000'000, 1);
    tr.text = ilcan::drivers::format_candump(tr.log);
    for (const LogEntry& e : tr.log.entries)
      tr.frames += e.kind == LogEntry::Kind::kFrame ? 1U : 0U;
    return tr;
  }();
  return t;
}

void set_counters(benchmark::State& state, std::size_t frames, std::size_t bytes) {
  state.counters["frames/s"] = benchmark::Counter(static_cast<double>(frames),
                                                  benchmark::Counter::kIsIterationInvariantRate);
  state.SetBytesProcessed(state.iterations() * static_cast<std::int64_t>(bytes));
}

void BM_ParseCandump(benchmark::State& state) {
  const Trace& t = trace();
  for (auto _ : state) {
    CandumpLog log = ilcan::drivers::parse_candump(t.text);
    benchmark::DoNotOptimize(log.entries.data());
    if (log.entries.size() != t.log.entries.size()) state.SkipWithError("entry count differs");
  }
  set_counters(state, t.frames, t.text.size());
}
BENCHMARK(BM_ParseCandump)->Unit(benchmark::kMillisecond);

void BM_ReadCandumpFile(benchmark::State& state) {
  const Trace& t = trace();
  const std::string path = "/tmp/ilcan_candump_bench_" + std::to_string(::getpid()) + ".log";
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (f == nullptr || std::fwrite(t.text.data(), 1, t.text.size(), f) != t.text.size()) {
    state.SkipWithError("cannot write the trace file");
    return;
  }
  std::fclose(f);
  for (auto _ : state) {
    CandumpLog log = ilcan::drivers::read_candump_file(path);
    benchmark::DoNotOptimize(log.entries.data());
  }
  std::remove(path.c_str());
  set_counters(state, t.frames, t.text.size());
}
BENCHMARK(BM_ReadCandumpFile)->Unit(benchmark::kMillisecond);

void BM_FormatEntry(benchmark::State& state) {
  // The real-time trace writer's cost per line: format_entry into a ring slot.
  const Trace& t = trace();
  std::vector<char> out(64U << 20U);
  std::size_t bytes = 0;
  for (auto _ : state) {
    std::size_t used = 0;
    for (const LogEntry& e : t.log.entries) {
      if (out.size() - used < ilcan::drivers::kMaxLogLine) used = 0;
      used += ilcan::drivers::format_entry(e, t.log.interfaces[e.iface], t.log.iface_width,
                                           out.data() + used);
    }
    benchmark::DoNotOptimize(out.data());
    bytes = t.text.size();
  }
  set_counters(state, t.frames, bytes);
}
BENCHMARK(BM_FormatEntry)->Unit(benchmark::kMillisecond);

void BM_FormatCandump(benchmark::State& state) {
  const Trace& t = trace();
  for (auto _ : state) {
    std::string s = ilcan::drivers::format_candump(t.log);
    benchmark::DoNotOptimize(s.data());
  }
  set_counters(state, t.frames, t.text.size());
}
BENCHMARK(BM_FormatCandump)->Unit(benchmark::kMillisecond);

void BM_ParseFrame(benchmark::State& state) {
  static constexpr std::array<const char*, 4> kFrames{
      "201#DF6AF1D8303E61CD", "18FF7523#C1D45597", "080#",
      "0CF00401##1BAC48A6A9E826BD6F0A890EA47CA738EB48C14EC53676DA43F9E9919878D972F"};
  CanFrame f;
  std::size_t i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(ilcan::drivers::parse_frame(kFrames[i++ & 3U], f));
    benchmark::DoNotOptimize(f);
  }
  state.counters["frames/s"] = benchmark::Counter(1, benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_ParseFrame);

// CPU time of this process [s]: on a shared machine, wall time also counts the others.
double cpu_seconds() {
  timespec ts{};
  ::clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + static_cast<double>(ts.tv_nsec) * 1e-9;
}

// --read FILE [--repeat N]: what scripts/bench-reader.sh compares with python-can.
int read_mode(const char* path, int repeat) {
  std::vector<double> wall;
  std::vector<double> cpu;
  std::size_t frames = 0;
  std::size_t entries = 0;
  for (int r = 0; r < repeat; ++r) {
    const double c0 = cpu_seconds();
    const auto t0 = std::chrono::steady_clock::now();
    const CandumpLog log = ilcan::drivers::read_candump_file(path);
    wall.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    cpu.push_back(cpu_seconds() - c0);
    frames = 0;
    for (const LogEntry& e : log.entries) frames += e.kind == LogEntry::Kind::kFrame ? 1U : 0U;
    entries = log.entries.size();
  }
  const double first = wall.front();
  std::sort(wall.begin(), wall.end());
  std::sort(cpu.begin(), cpu.end());
  std::printf(
      "frames=%zu entries=%zu runs=%d best_s=%.6f median_s=%.6f first_s=%.6f best_cpu_s=%.6f "
      "frames_per_s=%.0f frames_per_cpu_s=%.0f\n",
      frames, entries, repeat, wall.front(), wall[wall.size() / 2], first, cpu.front(),
      static_cast<double>(frames) / wall.front(), static_cast<double>(frames) / cpu.front());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--read") == 0 && i + 1 < argc) {
      int repeat = 5;
      for (int k = i + 2; k + 1 < argc; ++k)
        if (std::strcmp(argv[k], "--repeat") == 0) repeat = std::max(1, std::atoi(argv[k + 1]));
      try {
        return read_mode(argv[i + 1], repeat);
      } catch (const std::exception& e) {
        std::fprintf(stderr, "ilcan_candump_bench: %s\n", e.what());
        return 1;
      }
    }
  }
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
