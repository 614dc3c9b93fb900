// In-process simulated CAN network; the model is described in sim_bus.hpp.
#include "ilcan/drivers/sim_bus.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <utility>

#include "ilcan/drivers/error_frame.hpp"

namespace ilcan::drivers {
namespace detail {
namespace {

//! Fixed-capacity FIFO ring; storage is sized once at configure time, push/pop never allocate.
template <class T>
class Ring {
 public:
  void allocate(std::size_t capacity) {
    buf_.assign(capacity, T{});
    capacity_ = capacity;
  }
  [[nodiscard]] std::size_t size() const noexcept { return size_; }
  [[nodiscard]] bool empty() const noexcept { return size_ == 0; }
  [[nodiscard]] bool full() const noexcept { return size_ == capacity_; }
  [[nodiscard]] const T& front() const noexcept { return buf_[head_]; }
  //! The new last element, to be filled in place (no temporary: a frame is ~90 bytes, and
  //! one built on the stack and copied stalled store forwarding); null (nothing added) when full.
  [[nodiscard]] T* push_slot() noexcept {
    if (full()) return nullptr;
    std::size_t i = head_ + size_;
    if (i >= capacity_) i -= capacity_;
    ++size_;
    return &buf_[i];
  }
  void pop() noexcept {
    if (++head_ == capacity_) head_ = 0;
    --size_;
  }

 private:
  std::vector<T> buf_;
  std::size_t capacity_ = 0;  //!< buf_.size(), kept (the size of T is not a power of two)
  std::size_t head_ = 0;
  std::size_t size_ = 0;
};

//! SplitMix64 (Steele, Lea, Flood 2014): small, fast, good enough for injection decisions.
class SplitMix64 {
 public:
  explicit SplitMix64(std::uint64_t seed) noexcept : s_(seed) {}
  std::uint64_t next() noexcept {
    std::uint64_t z = (s_ += 0x9E3779B97F4A7C15ULL);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
  }
  //! Uniform in [0, 1).
  double uniform() noexcept { return static_cast<double>(next() >> 11) * 0x1.0p-53; }

 private:
  std::uint64_t s_;
};

}  // namespace

struct TxEntry {
  CanFrame frame;
  std::int64_t t_enq_ns = 0;  //!< virtual time it was sent [ns]
};

struct SimPortState {
  struct Iface {
    std::size_t bus = 0;  //!< network bus index
    Ring<TxEntry> tx;     //!< frames waiting; the head is the one on the bus, if any
    BusCounters counters;
  };
  std::size_t index = 0;
  std::vector<Iface> ifaces;
  Ring<RxFrame> rx;
  bool tx_echo = false;
  bool one_shot = false;

  void push_rx(std::uint8_t iface, const CanFrame& f, std::int64_t t_ns, bool echo) noexcept {
    RxFrame* r = rx.push_slot();
    if (r == nullptr) {
      ++ifaces[iface].counters.rx_dropped;
      return;
    }
    r->frame = f;
    r->t_ns = t_ns;
    r->iface = iface;
    r->tx_echo = echo;
  }
};

struct BusState {
  enum class Phase : std::uint8_t { kIdle, kFrame, kTail };
  struct Link {
    SimPortState* port = nullptr;
    std::uint8_t iface = 0;  //!< the port's interface index for this bus
  };

  SimBusConfig config;
  SimBusStats stats;
  std::vector<Link> links;  //!< attached ports in attach order (the arbitration tie-break)
  SplitMix64 rng{0};
  Phase phase = Phase::kIdle;
  std::int64_t free_ns = 0;     //!< kIdle: when it became free; kFrame/kTail: when it will [ns]
  std::int64_t deliver_ns = 0;  //!< kFrame: end of EOF (or of the error delimiter) [ns]
  std::size_t current = 0;      //!< link of the frame on the bus
  bool current_error = false;   //!< the frame on the bus is destroyed by a bus error
  bool current_lost = false;    //!< the frame on the bus reaches no receiver
  bool force_error = false;     //!< inject_bus_error() pending
  std::size_t pending = 0;      //!< frames in all TX queues of this bus
  std::int64_t next_ns = kSimNever;  //!< next_event() as advance_to last computed it [ns]

  [[nodiscard]] std::int64_t next_event() const noexcept {
    switch (phase) {
      case Phase::kFrame:
        return deliver_ns;
      case Phase::kTail:
        return free_ns;
      case Phase::kIdle:
        break;
    }
    if (pending == 0) return kSimNever;
    std::int64_t first = kSimNever;
    for (const Link& l : links) {
      const auto& tx = l.port->ifaces[l.iface].tx;
      if (!tx.empty()) first = std::min(first, tx.front().t_enq_ns);
    }
    return std::max(first, free_ns);
  }
};

struct SimState {
  std::uint64_t seed = 1;
  std::int64_t now_ns = 0;
  std::vector<std::unique_ptr<BusState>> buses;
  std::vector<std::unique_ptr<SimPortState>> ports;
};

namespace {

// Arbitration field in wire order, smaller wins: base id, RTR|SRR|RRS, IDE, extended id,
// RTR|RRS, then FDF (r0/r1 of a classic frame are dominant). See sim_bus.hpp.
std::uint64_t arbitration_key(const CanFrame& f) noexcept {
  const std::uint64_t rtr = (f.remote() && !f.fd()) ? 1U : 0U;
  std::uint64_t k = 0;
  if (f.extended()) {
    const std::uint64_t id = f.id & kExtendedIdMask;
    k = ((id >> 18) << 21) | (1ULL << 20) | (1ULL << 19) | ((id & 0x3FFFFU) << 1) | rtr;
  } else {
    k = (static_cast<std::uint64_t>(f.id & kStandardIdMask) << 21) | (rtr << 20);
  }
  return (k << 1) | (f.fd() ? 1U : 0U);
}

bool sendable(const CanFrame& f, bool fd_bus) noexcept {
  if (f.error()) return false;
  if (f.id > (f.extended() ? kExtendedIdMask : kStandardIdMask)) return false;
  if (f.fd()) return fd_bus && !f.remote() && fd_len_valid(f.len) && f.len8_dlc == 0;
  if (f.len > kClassicMaxLen) return false;
  return f.len8_dlc == 0 ||
         (f.len == kClassicMaxLen && f.len8_dlc > kClassicMaxLen && f.len8_dlc <= 15);
}

std::int64_t nominal_bits_ns(std::uint32_t bits, const BusTiming& t) noexcept {
  return bits_to_ns(FrameBits{bits, 0}, t);
}

void start_frame(BusState& b, std::int64_t t) noexcept {
  std::size_t winner = b.links.size();
  std::uint64_t best = 0;
  for (std::size_t i = 0; i < b.links.size(); ++i) {
    const auto& tx = b.links[i].port->ifaces[b.links[i].iface].tx;
    if (tx.empty() || tx.front().t_enq_ns > t) continue;
    const std::uint64_t k = arbitration_key(tx.front().frame);
    if (winner == b.links.size() || k < best) {  // strict: ties stay with the earlier port
      winner = i;
      best = k;
    }
  }
  if (winner == b.links.size()) return;  // unreachable: next_event() found a head <= t
  const CanFrame& f = b.links[winner].port->ifaces[b.links[winner].iface].tx.front().frame;
  const BusTiming& timing = b.config.timing;
  // Always two draws per frame: the random sequence depends on the traffic only.
  const double u_error = b.rng.uniform();
  const double u_loss = b.rng.uniform();
  b.current = winner;
  b.current_error = b.force_error || u_error < b.config.error_probability;
  b.current_lost = !b.current_error && u_loss < b.config.loss_probability;
  b.force_error = false;
  const std::int64_t wire = exact_wire_time_ns(f, timing);
  if (b.current_error) {
    // Destroyed at the end of the ACK delimiter (wire time less EOF and intermission), then
    // error flags and delimiter (20 bits) and the intermission (3 bits).
    const std::int64_t ack_end = t + wire - nominal_bits_ns(7 + kIntermissionBits, timing);
    b.deliver_ns = ack_end + nominal_bits_ns(kErrorSequenceBits - kIntermissionBits, timing);
    b.free_ns = ack_end + nominal_bits_ns(kErrorSequenceBits, timing);
  } else {
    b.deliver_ns = t + wire - nominal_bits_ns(kIntermissionBits, timing);
    b.free_ns = t + wire;
  }
  b.stats.busy_ns += b.free_ns - t;
  b.phase = BusState::Phase::kFrame;
}

void deliver_frame(BusState& b) noexcept {
  const BusState::Link& sender = b.links[b.current];
  auto& tx = sender.port->ifaces[sender.iface].tx;
  const std::int64_t t = b.deliver_ns;
  if (b.current_error) {
    ++b.stats.bus_errors;
    const CanFrame e = make_error_frame(kErrProt | kErrBusError, 0, 0, 0);
    for (const BusState::Link& l : b.links) l.port->push_rx(l.iface, e, t, false);
    if (sender.port->one_shot) {
      tx.pop();
      --b.pending;
    }
  } else {
    ++b.stats.frames;
    if (b.current_lost) ++b.stats.lost;
    const CanFrame& f = tx.front().frame;
    for (std::size_t i = 0; i < b.links.size(); ++i) {
      const BusState::Link& l = b.links[i];
      if (i == b.current) {
        if (l.port->tx_echo) l.port->push_rx(l.iface, f, t, true);
      } else if (b.current_lost) {
        ++l.port->ifaces[l.iface].counters.rx_dropped;
      } else {
        l.port->push_rx(l.iface, f, t, false);
      }
    }
    tx.pop();
    --b.pending;
  }
  b.phase = BusState::Phase::kTail;
}

const BusCounters kZeroCounters{};
const SimBusStats kZeroStats{};

}  // namespace
}  // namespace detail

// ---- SimPort ----------------------------------------------------------------------------------

SimPort::SimPort(detail::SimState& net, detail::SimPortState& state) noexcept
    : net_(&net), state_(&state) {}

SimPort::~SimPort() = default;

std::size_t SimPort::interface_count() const noexcept { return state_->ifaces.size(); }

std::string_view SimPort::interface_name(std::size_t i) const noexcept {
  if (i >= state_->ifaces.size()) return {};
  return net_->buses[state_->ifaces[i].bus]->config.name;
}

bool SimPort::fd_capable(std::size_t i) const noexcept {
  if (i >= state_->ifaces.size()) return false;
  return net_->buses[state_->ifaces[i].bus]->config.timing.fd();
}

SendResult SimPort::send(std::size_t iface, std::span<const CanFrame> frames) noexcept {
  if (iface >= state_->ifaces.size()) return {0, BusStatus::kInvalid};
  auto& ifc = state_->ifaces[iface];
  detail::BusState& bus = *net_->buses[ifc.bus];
  const bool fd_bus = bus.config.timing.fd();
  for (std::size_t k = 0; k < frames.size(); ++k) {
    if (!detail::sendable(frames[k], fd_bus)) return {k, BusStatus::kInvalid};
    detail::TxEntry* e = ifc.tx.push_slot();
    if (e == nullptr) {
      ++ifc.counters.tx_enobufs;
      return {k, BusStatus::kNoBuffers};
    }
    e->frame = frames[k];
    e->t_enq_ns = net_->now_ns;
    ++ifc.counters.tx_frames;
    ++bus.pending;
  }
  return {frames.size(), BusStatus::kOk};
}

std::size_t SimPort::receive(std::span<RxFrame> out) noexcept {
  auto& rx = state_->rx;
  const std::size_t n = std::min(out.size(), rx.size());
  for (std::size_t k = 0; k < n; ++k) {
    out[k] = rx.front();
    rx.pop();
    BusCounters& c = state_->ifaces[out[k].iface].counters;
    ++c.rx_frames;
    if (out[k].frame.error()) ++c.rx_error_frames;
  }
  return n;
}

const BusCounters& SimPort::counters(std::size_t i) const noexcept {
  if (i >= state_->ifaces.size()) return detail::kZeroCounters;
  return state_->ifaces[i].counters;
}

std::size_t SimPort::index() const noexcept { return state_->index; }

std::size_t SimPort::bus_of(std::size_t i) const noexcept {
  return i < state_->ifaces.size() ? state_->ifaces[i].bus : kSimNoBus;
}

std::size_t SimPort::tx_pending(std::size_t i) const noexcept {
  return i < state_->ifaces.size() ? state_->ifaces[i].tx.size() : 0;
}

std::size_t SimPort::rx_pending() const noexcept { return state_->rx.size(); }

// ---- SimNetwork -------------------------------------------------------------------------------

SimNetwork::SimNetwork(std::uint64_t seed) : state_(std::make_unique<detail::SimState>()) {
  state_->seed = seed;
}

SimNetwork::~SimNetwork() = default;

std::size_t SimNetwork::add_bus(SimBusConfig config) {
  const auto where = [&] { return "SimNetwork::add_bus('" + config.name + "'): "; };
  if (config.name.empty()) throw std::invalid_argument("SimNetwork::add_bus: empty bus name");
  for (const auto& b : state_->buses) {
    if (b->config.name == config.name) {
      throw std::invalid_argument(where() + "a bus of that name exists already");
    }
  }
  if (config.timing.bitrate == 0) {
    throw std::invalid_argument(where() + "bitrate must be > 0 bit/s, found 0");
  }
  const auto check_p = [&](double p, const char* what) {
    if (!(p >= 0.0 && p <= 1.0)) {
      throw std::invalid_argument(where() + what + " must be in 0..1, found " + std::to_string(p));
    }
  };
  check_p(config.loss_probability, "loss_probability");
  check_p(config.error_probability, "error_probability");
  auto b = std::make_unique<detail::BusState>();
  const std::size_t index = state_->buses.size();
  // Each bus its own stream, derived from the seed and the bus index.
  b->rng = detail::SplitMix64(state_->seed ^ (0xD1B54A32D192ED03ULL * (index + 1)));
  b->free_ns = state_->now_ns;
  b->config = std::move(config);
  state_->buses.push_back(std::move(b));
  return index;
}

SimPort& SimNetwork::attach(const SimPortConfig& config) {
  const std::string where = "SimNetwork::attach (port " + std::to_string(ports_.size()) + "): ";
  if (config.buses.empty()) throw std::invalid_argument(where + "expected at least one bus");
  if (config.buses.size() > 256) {
    throw std::invalid_argument(where + "at most 256 buses per port, found " +
                                std::to_string(config.buses.size()));
  }
  for (std::size_t i = 0; i < config.buses.size(); ++i) {
    if (config.buses[i] >= state_->buses.size()) {
      throw std::invalid_argument(where + "bus index " + std::to_string(config.buses[i]) +
                                  " does not exist (the network has " +
                                  std::to_string(state_->buses.size()) + " buses)");
    }
    for (std::size_t j = 0; j < i; ++j) {
      if (config.buses[j] == config.buses[i]) {
        throw std::invalid_argument(where + "bus index " + std::to_string(config.buses[i]) +
                                    " listed twice");
      }
    }
  }
  if (config.rx_capacity == 0 || config.tx_capacity == 0) {
    throw std::invalid_argument(where + "rx_capacity and tx_capacity must be > 0, found " +
                                std::to_string(config.rx_capacity) + " and " +
                                std::to_string(config.tx_capacity));
  }

  auto st = std::make_unique<detail::SimPortState>();
  st->index = ports_.size();
  st->tx_echo = config.tx_echo;
  st->one_shot = config.one_shot;
  st->rx.allocate(config.rx_capacity);
  st->ifaces.resize(config.buses.size());
  for (std::size_t i = 0; i < config.buses.size(); ++i) {
    st->ifaces[i].bus = config.buses[i];
    st->ifaces[i].tx.allocate(config.tx_capacity);
  }
  // Reserve everything before linking, so a failed allocation leaves the network unchanged.
  state_->ports.reserve(state_->ports.size() + 1);
  ports_.reserve(ports_.size() + 1);
  for (std::size_t b : config.buses) {
    auto& links = state_->buses[b]->links;
    links.reserve(links.size() + 1);
  }
  auto port = std::unique_ptr<SimPort>(new SimPort(*state_, *st));
  for (std::size_t i = 0; i < config.buses.size(); ++i)
    state_->buses[config.buses[i]]->links.push_back({st.get(), static_cast<std::uint8_t>(i)});
  state_->ports.push_back(std::move(st));
  ports_.push_back(std::move(port));
  return *ports_.back();
}

std::vector<std::size_t> SimNetwork::all_buses() const {
  std::vector<std::size_t> v(state_->buses.size());
  for (std::size_t i = 0; i < v.size(); ++i) v[i] = i;
  return v;
}

void SimNetwork::advance_to(std::int64_t t_ns) noexcept {
  if (t_ns < state_->now_ns) return;
  auto& buses = state_->buses;
  // An event changes only its own bus's next event (a delivery fills RX rings, not TX queues;
  // nothing is sent in here), so each bus's is computed once and then after its own events.
  for (auto& b : buses) b->next_ns = b->next_event();
  for (;;) {
    std::int64_t first = kSimNever;
    std::size_t which = buses.size();
    for (std::size_t i = 0; i < buses.size(); ++i) {
      const std::int64_t e = buses[i]->next_ns;
      if (e < first) {  // strict: ties go to the lower bus index
        first = e;
        which = i;
      }
    }
    if (which == buses.size() || first > t_ns) break;
    detail::BusState& b = *buses[which];
    switch (b.phase) {
      case detail::BusState::Phase::kIdle:
        detail::start_frame(b, first);
        break;
      case detail::BusState::Phase::kFrame:
        detail::deliver_frame(b);
        break;
      case detail::BusState::Phase::kTail:
        b.phase = detail::BusState::Phase::kIdle;
        break;
    }
    b.next_ns = b.next_event();
  }
  state_->now_ns = t_ns;
}

void SimNetwork::advance_by(std::int64_t dt_ns) noexcept {
  if (dt_ns > 0) advance_to(state_->now_ns + dt_ns);
}

std::int64_t SimNetwork::now_ns() const noexcept { return state_->now_ns; }

std::int64_t SimNetwork::next_event_ns() const noexcept {
  std::int64_t first = kSimNever;
  for (const auto& b : state_->buses) first = std::min(first, b->next_event());
  return first;
}

bool SimNetwork::idle() const noexcept {
  for (const auto& b : state_->buses)
    if (b->phase != detail::BusState::Phase::kIdle || b->pending != 0) return false;
  return true;
}

void SimNetwork::inject_bus_error(std::size_t b) noexcept {
  if (b < state_->buses.size()) state_->buses[b]->force_error = true;
}

std::size_t SimNetwork::bus_count() const noexcept { return state_->buses.size(); }

const SimBusConfig& SimNetwork::bus_config(std::size_t b) const noexcept {
  return state_->buses[b]->config;
}

const SimBusStats& SimNetwork::bus_stats(std::size_t b) const noexcept {
  return b < state_->buses.size() ? state_->buses[b]->stats : detail::kZeroStats;
}

std::size_t SimNetwork::port_count() const noexcept { return ports_.size(); }

SimPort& SimNetwork::port(std::size_t p) noexcept { return *ports_[p]; }

}  // namespace ilcan::drivers
