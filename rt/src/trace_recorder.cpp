// The controller's trace writer (trace_recorder.hpp).
#include "ilcan/rt/trace_recorder.hpp"

#include <algorithm>
#include <chrono>
#include <stdexcept>

namespace ilcan::rt {

namespace {
std::size_t widest(const std::vector<std::string>& names) {
  std::size_t w = 0;
  for (const auto& n : names) w = std::max(w, n.size());
  return w;
}
}  // namespace

TraceRecorder::TraceRecorder(const std::string& path, std::vector<std::string> iface_names,
                             std::size_t capacity, std::int64_t epoch_ns)
    : path_(path),
      names_(std::move(iface_names)),
      epoch_ns_(epoch_ns),
      ring_(capacity),
      writer_(path, widest(names_)),
      batch_(4096) {
  if (names_.empty()) throw std::invalid_argument("trace recorder: no interface names");
}

TraceRecorder::~TraceRecorder() {
  try {
    close();
  } catch (...) {  // a destructor must not throw; close() reports the error to callers
  }
}

bool TraceRecorder::record(const drivers::RxFrame& f) noexcept {
  if (!ring_.try_push(f)) {
    dropped_.fetch_add(1, std::memory_order_relaxed);
    return false;
  }
  recorded_.fetch_add(1, std::memory_order_relaxed);
  return true;
}

void TraceRecorder::write_batch(std::size_t n) {
  for (std::size_t i = 0; i < n; ++i) {
    const drivers::RxFrame& f = batch_[i];
    const std::int64_t t = f.t_ns + epoch_ns_;
    drivers::LogEntry e;
    e.sec = static_cast<std::uint64_t>(t / 1'000'000'000);
    e.nsec = static_cast<std::uint32_t>(t % 1'000'000'000);
    e.frame = f.frame;
    const std::string& name = f.iface < names_.size() ? names_[f.iface] : names_.back();
    writer_.write(e, name);
    ++written_;
  }
}

void TraceRecorder::drain() {
  for (;;) {
    const std::size_t n = ring_.pop_into(std::span<drivers::RxFrame>(batch_));
    if (n == 0) return;
    write_batch(n);
  }
}

void TraceRecorder::start(int poll_ms) {
  if (running_.exchange(true)) return;
  thread_ = std::thread([this, poll_ms] {
    try {
      while (running_.load(std::memory_order_acquire)) {
        drain();
        std::this_thread::sleep_for(std::chrono::milliseconds(poll_ms));
      }
    } catch (const std::exception& e) {
      thread_error_ = e.what();
    }
  });
}

void TraceRecorder::close() {
  if (closed_) return;
  if (running_.exchange(false) && thread_.joinable()) thread_.join();
  closed_ = true;
  if (!thread_error_.empty()) throw std::runtime_error("trace " + path_ + ": " + thread_error_);
  drain();
  writer_.close();
}

}  // namespace ilcan::rt
