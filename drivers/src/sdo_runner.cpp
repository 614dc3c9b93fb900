// Configure-time exchanges run to completion (sdo_runner.hpp).
#include "ilcan/drivers/sdo_runner.hpp"

#include <time.h>

#include <algorithm>
#include <array>

#include "canopen_text.hpp"
#include "ilcan/drivers/nmt.hpp"
#include "ilcan/drivers/sim_bus.hpp"

namespace ilcan::drivers::canopen {

BusClock wall_clock(std::int64_t poll_ns) {
  if (poll_ns <= 0)
    throw std::invalid_argument("wall_clock: poll period must be > 0 ns, found " +
                                std::to_string(poll_ns));
  const auto now = [] {
    timespec ts{};
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
  };
  BusClock c;
  c.now = now;
  c.wait = [now, poll_ns](std::int64_t until_ns) {
    const std::int64_t d = std::min(until_ns - now(), poll_ns);
    if (d <= 0) return;
    timespec ts{};
    ts.tv_sec = static_cast<time_t>(d / 1'000'000'000);
    ts.tv_nsec = static_cast<long>(d % 1'000'000'000);
    clock_nanosleep(CLOCK_MONOTONIC, 0, &ts, nullptr);
  };
  return c;
}

BusClock sim_clock(SimNetwork& net, std::function<void(std::int64_t now_ns)> step,
                   std::int64_t step_ns) {
  if (step_ns <= 0)
    throw std::invalid_argument("sim_clock: step must be > 0 ns, found " + std::to_string(step_ns));
  BusClock c;
  c.now = [&net] { return net.now_ns(); };
  c.wait = [&net, step = std::move(step), step_ns](std::int64_t until_ns) {
    if (until_ns <= net.now_ns()) return;
    net.advance_to(std::min(until_ns, net.now_ns() + step_ns));
    if (step) step(net.now_ns());
  };
  return c;
}

SdoTransferError::SdoTransferError(const SdoClient& c, int attempts)
    : std::runtime_error(attempts > 1 ? c.describe() + "; " + std::to_string(attempts) +
                                            " attempts"
                                      : c.describe()),
      node_(c.node()),
      iface_(c.iface()),
      index_(c.index()),
      sub_(c.subindex()),
      direction_(c.direction()),
      status_(c.status()),
      error_(c.error()),
      abort_code_(c.abort_code()) {}

SdoRunner::SdoRunner(CanBus& bus, BusClock clock, FrameObserver observer)
    : bus_(&bus), clock_(std::move(clock)), observer_(std::move(observer)) {
  if (!clock_.now || !clock_.wait)
    throw std::invalid_argument("SdoRunner: the clock needs both now() and wait()");
}

SdoRunner::~SdoRunner() = default;

std::string SdoRunner::node_name(std::size_t iface, std::uint8_t node) const {
  return detail::node_name(*bus_, iface, node);
}

SdoClient& SdoRunner::client(std::size_t iface, std::uint8_t node) {
  for (auto& c : clients_)
    if (c->iface() == iface && c->node() == node) return *c;
  clients_.push_back(std::make_unique<SdoClient>(*bus_, iface, node));
  return *clients_.back();
}

std::optional<RxFrame> SdoRunner::pump(const std::function<bool(const RxFrame&)>* match) {
  std::array<RxFrame, 32> buf{};
  std::optional<RxFrame> hit;
  for (std::size_t n; (n = bus_->receive(buf)) > 0;) {
    for (std::size_t i = 0; i < n; ++i) {
      const RxFrame& rx = buf[i];
      ++received_;
      if (active_ != nullptr) active_->on_frame(rx);
      Emcy e;
      const EmcyStatus es = rx.tx_echo ? EmcyStatus::kNotEmcy : decode_emcy(rx.frame, e);
      if (es == EmcyStatus::kOk || es == EmcyStatus::kShort) emcy_log_.emplace_back(rx.iface, e);
      if (observer_) observer_(rx);
      if (!hit && match != nullptr && (*match)(rx)) hit = rx;
    }
  }
  return hit;
}

void SdoRunner::idle_wait(std::int64_t until_ns) { clock_.wait(until_ns); }

SdoStatus SdoRunner::run(SdoClient& c) {
  active_ = &c;
  struct Reset {
    SdoClient** p;
    ~Reset() { *p = nullptr; }
  } reset{&active_};
  std::int64_t last_now = clock_.now();
  std::uint64_t stalled = 0;
  for (;;) {
    pump(nullptr);
    const std::int64_t now = clock_.now();
    if (c.poll(now) != SdoStatus::kInProgress) break;
    stalled = now == last_now ? stalled + 1 : 0;
    last_now = now;
    if (stalled > 1'000'000)
      throw std::logic_error("SdoRunner: the clock does not advance (wait() returns at once)");
    idle_wait(c.deadline_ns());
  }
  // A refused abort or last request: give the bus a moment to take it.
  for (int i = 0; i < 100 && c.tx_pending(); ++i) {
    idle_wait(clock_.now() + 100'000);
    c.poll(clock_.now());
  }
  return c.status();
}

void SdoRunner::finish(const SdoClient& c, int attempts) const {
  if (c.status() != SdoStatus::kDone) throw SdoTransferError(c, attempts);
}

std::vector<std::uint8_t> SdoRunner::upload(std::size_t iface, std::uint8_t node,
                                            std::uint16_t index, std::uint8_t sub,
                                            std::int64_t timeout_ns, std::size_t max_bytes) {
  SdoClient& c = client(iface, node);
  std::vector<std::uint8_t> out(max_bytes);
  int attempt = 0;
  for (;;) {
    ++attempt;
    if (!c.start_upload(index, sub, out, clock_.now(), timeout_ns))
      throw std::logic_error(node_name(iface, node) + ": SDO upload " +
                             detail::object(index, sub) +
                             " started while another transfer is in progress");
    if (run(c) == SdoStatus::kDone || c.error() != SdoError::kTimeout || attempt > retries_) break;
    ++retried_;
  }
  finish(c, attempt);
  if (attempt > 1) wait(timeout_ns);  // a late answer to a timed-out request: dropped here
  last_size_indicated_ = c.size_indicated();
  out.resize(c.size());
  return out;
}

void SdoRunner::download(std::size_t iface, std::uint8_t node, std::uint16_t index,
                         std::uint8_t sub, std::span<const std::uint8_t> data,
                         std::int64_t timeout_ns) {
  SdoClient& c = client(iface, node);
  const int retries = data.size() <= 4 ? retries_ : 0;  // expedited only
  int attempt = 0;
  for (;;) {
    ++attempt;
    if (!c.start_download(index, sub, data, clock_.now(), timeout_ns))
      throw std::logic_error(node_name(iface, node) + ": SDO download " +
                             detail::object(index, sub) +
                             " started while another transfer is in progress");
    if (run(c) == SdoStatus::kDone || c.error() != SdoError::kTimeout || attempt > retries) break;
    ++retried_;
  }
  finish(c, attempt);
  if (attempt > 1) wait(timeout_ns);  // a late answer to a timed-out request: dropped here
}

void SdoRunner::check_size(std::size_t iface, std::uint8_t node, std::uint16_t index,
                           std::uint8_t sub, std::size_t got, std::size_t want,
                           const char* type) const {
  if (got == want || (got > want && !last_size_indicated_)) return;
  throw std::runtime_error(node_name(iface, node) + ": SDO upload " + detail::object(index, sub) +
                           " returned " + std::to_string(got) + " bytes, expected " +
                           std::to_string(want) + " (" + type + ")");
}

void SdoRunner::send(std::size_t iface, const CanFrame& f, std::int64_t timeout_ns) {
  const std::int64_t deadline = clock_.now() + timeout_ns;
  for (;;) {
    const BusStatus st = bus_->send(iface, std::span<const CanFrame>(&f, 1)).status;
    if (st == BusStatus::kOk) return;
    const bool retry = st == BusStatus::kWouldBlock || st == BusStatus::kNoBuffers;
    if (!retry || clock_.now() >= deadline) {
      std::string name(bus_->interface_name(iface));
      if (name.empty()) name = "interface " + std::to_string(iface);
      throw std::runtime_error(name + ": sending frame " + detail::hex(f.id, 3) +
                               " failed: " + std::string(to_string(st)) +
                               (retry ? " for " + detail::ms(timeout_ns) : std::string()));
    }
    pump(nullptr);
    idle_wait(std::min(deadline, clock_.now() + 100'000));
  }
}

void SdoRunner::send_nmt(std::size_t iface, NmtCommand command, std::uint8_t node) {
  send(iface, nmt_frame(command, node));
}

std::optional<RxFrame> SdoRunner::wait_for(const std::function<bool(const RxFrame&)>& match,
                                           std::int64_t timeout_ns) {
  const std::int64_t deadline = clock_.now() + timeout_ns;
  for (;;) {
    if (auto hit = pump(&match)) return hit;
    if (clock_.now() >= deadline) return std::nullopt;
    idle_wait(deadline);
  }
}

void SdoRunner::wait(std::int64_t duration_ns) {
  const std::int64_t deadline = clock_.now() + duration_ns;
  for (;;) {
    pump(nullptr);
    if (clock_.now() >= deadline) return;
    idle_wait(deadline);
  }
}

std::optional<Emcy> SdoRunner::last_emcy(std::size_t iface, std::uint8_t node) const {
  for (auto it = emcy_log_.rbegin(); it != emcy_log_.rend(); ++it)
    if (it->first == iface && it->second.node == node) return it->second;
  return std::nullopt;
}

}  // namespace ilcan::drivers::canopen
