#include "ilcan/drivers/trace_report.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <map>
#include <stdexcept>
#include <utility>

#include "ilcan/drivers/canopen.hpp"
#include "ilcan/drivers/emcy.hpp"
#include "ilcan/drivers/heartbeat.hpp"
#include "ilcan/drivers/load_windows.hpp"
#include "ilcan/drivers/nmt.hpp"
#include "ilcan/drivers/pdo.hpp"
#include "ilcan/drivers/trace_stats.hpp"

namespace ilcan::drivers {
namespace {

namespace co = canopen;

// dt − T for a SYNC interval dt [ns], saturating: after a step back from a stamp past 2262
// (saturated to INT64_MAX) an interval is near INT64_MIN, and dt − T or |dt − T| would overflow.
std::int64_t minus_period(std::int64_t dt, std::int64_t period_ns) {
  constexpr std::int64_t kMin = std::numeric_limits<std::int64_t>::min() + 1;
  return dt < kMin + period_ns ? kMin : dt - period_ns;
}

//! The element at round(p (n - 1)) of the sorted values given as ascending bins; 0 when empty.
std::int64_t percentile(const std::vector<ValueHistogram::Bin>& bins, std::uint64_t n, double p) {
  if (n == 0) return 0;
  const auto i = static_cast<std::uint64_t>(std::lround(p * static_cast<double>(n - 1)));
  return nth_value(bins, i);
}

//! A series of integer values [ns]: its exact distribution (memory per distinct value, so a
//! streamed trace of any length fits), and with keep_values every value in order.
class Series {
 public:
  void add(std::int64_t v) {
    h_.add(v);
    if (keep_) all_.push_back(v);
  }
  void keep_values(bool keep) { keep_ = keep; }
  [[nodiscard]] std::uint64_t size() const { return h_.count(); }
  [[nodiscard]] std::vector<ValueHistogram::Bin> bins() const { return h_.sorted(); }
  //! The figures; the values moved out.
  [[nodiscard]] TraceSeries finish(const std::vector<ValueHistogram::Bin>& bins) {
    TraceSeries s;
    s.count = h_.count();
    s.min = percentile(bins, s.count, 0);
    s.p50 = percentile(bins, s.count, 0.5);
    s.p99 = percentile(bins, s.count, 0.99);
    s.max = percentile(bins, s.count, 1);
    s.values = std::move(all_);
    return s;
  }

 private:
  ValueHistogram h_;
  bool keep_ = false;
  std::vector<std::int64_t> all_;
};

//! exact_wire_time_ns of classic frames, remembered: CANopen traces repeat many frames bit for
//! bit (SYNC, heartbeats, steady setpoints: half of examples/robot-1khz.log), and the exact
//! length (CRC, stuff bits) costs more than the rest of a frame's report.
class WireTimes {
 public:
  explicit WireTimes(const BusTiming& timing) : timing_(timing) {
    for (std::uint32_t n = 0; n < ns_of_bits_.size(); ++n)
      ns_of_bits_[n] = bits_to_ns({n, 0}, timing);
  }
  std::int64_t operator()(const CanFrame& f) {
    if (f.fd() || f.error() || f.len > 8) return ns(exact_bits(f));
    std::uint64_t data = 0;
    std::memcpy(&data, f.data.data(), 8);  // bytes past len are zero
    const std::uint64_t meta = (std::uint64_t{f.id} << 24U) | (std::uint64_t{f.flags} << 16U) |
                               (std::uint64_t{f.len} << 8U) | f.len8_dlc;
    const std::uint64_t h = (data * 0x9E3779B97F4A7C15ULL) ^ (meta * 0xC2B2AE3D27D4EB4FULL);
    Slot& s = slots_[h >> 52U];
    if (s.ns >= 0 && s.data == data && s.meta == meta) return s.ns;
    s = {data, meta, ns(exact_bits(f))};
    return s.ns;
  }

 private:
  struct Slot {
    std::uint64_t data = 0;
    std::uint64_t meta = 0;
    std::int64_t ns = -1;
  };
  std::int64_t ns(const FrameBits& b) const {
    if (b.data == 0 && b.nominal < ns_of_bits_.size()) return ns_of_bits_[b.nominal];
    return bits_to_ns(b, timing_);
  }
  BusTiming timing_;
  std::array<std::int64_t, 256> ns_of_bits_{};
  std::vector<Slot> slots_ = std::vector<Slot>(4096);
};

// Worse = smaller enum value (bus-off first), unknown the least informative.
bool worse(BusCondition a, BusCondition b) {
  if (b == BusCondition::kUnknown) return a != b;
  return a != BusCondition::kUnknown && static_cast<int>(a) < static_cast<int>(b);
}

std::string statusword_event(std::uint16_t sw, const char* source) {
  char hex[16];
  std::snprintf(hex, sizeof hex, "0x%04X", sw);
  return std::string(co::to_string(co::decode_statusword(sw))) + " (statusword " + hex + ", " +
         source + ")";
}

}  // namespace

struct TraceReportBuilder::State {
  struct Bus {
    explicit Bus(const TraceReportBus& b) : wire(b.timing) {}
    BusReport r;
    std::int64_t last_sync = -1;  // the last SYNC in file order [ns]; -1: none yet
    std::int64_t prev_sync = -1;  // the one before it
    Series sync_intervals;
    LoadWindows load_windows{LoadReport::kWindowNs};
    WireTimes wire;
    // RPDO coherence in the current SYNC window.
    std::uint64_t window_mask = 0;
    bool window_dup = false;
    std::uint64_t expected_mask = 0;  // drives of this bus that sent an RPDO1 at all
    // The master's heartbeat.
    std::int64_t master_last = -1;
    Series master_gaps;
  };
  struct Node {
    NodeReport r;
    int last_state = -1;
    Series latency;
    std::int64_t last_beat = 0;
    Series beat_gaps;
    co::NmtState nmt = co::NmtState::kUnknown;
    std::uint32_t producer_ms = 0;  // 0x1017 written by SDO in the trace (0: not seen)
  };

  explicit State(const TraceReportSetup& setup) {
    buses.reserve(setup.buses.size());
    for (const TraceReportBus& b : setup.buses) {
      buses.emplace_back(b);
      buses.back().r.name = b.name;
      buses.back().r.interface = b.interface;
      buses.back().sync_intervals.keep_values(setup.keep_series);
      buses.back().master_gaps.keep_values(setup.keep_series);
      names.push_back(b.interface);
    }
    auto add_node = [&](const TraceReportDevice& d, bool drive) {
      Node n;
      n.r.name = d.name;
      n.r.bus = d.bus;
      n.r.node = d.node;
      n.r.drive = drive;
      n.latency.keep_values(setup.keep_series);
      n.beat_gaps.keep_values(setup.keep_series);
      nodes.push_back(std::move(n));
    };
    for (const TraceReportDevice& d : setup.drives) add_node(d, true);
    if (setup.imu) add_node(*setup.imu, false);
    period_ns = setup.sync_period_us * 1e3;
  }

  std::vector<Bus> buses;
  std::vector<Node> nodes;
  std::vector<std::string> names;   // the buses' trace interfaces
  std::vector<std::size_t> bus_of;  // trace interface → bus, as the interfaces appear
  std::vector<TraceEvent> nmt;
  std::map<std::pair<std::size_t, std::uint8_t>, std::uint64_t> foreign_heartbeats;
  std::uint64_t entries = 0;
  std::uint64_t frames = 0;
  std::uint64_t unmapped = 0;
  std::uint64_t unknown_ifaces = 0;
  std::int64_t t0 = -1;
  std::int64_t t_last = 0;
  double period_ns = 0;
};

TraceReportBuilder::TraceReportBuilder(TraceReportSetup setup, FrameDirectory directory)
    : setup_(std::move(setup)), directory_(std::move(directory)) {
  if (setup_.sync_period_us == 0)
    throw std::invalid_argument("trace report: a SYNC period of 0 us (expected > 0)");
  if (directory_.bus_count() != setup_.buses.size())
    throw std::invalid_argument("trace report: a frame directory of " +
                                std::to_string(directory_.bus_count()) + " bus(es) for " +
                                std::to_string(setup_.buses.size()) + " configured");
  auto check = [&](const TraceReportDevice& d) {
    if (d.bus >= setup_.buses.size())
      throw std::invalid_argument("trace report: device " + d.name + " on bus index " +
                                  std::to_string(d.bus) + " of " +
                                  std::to_string(setup_.buses.size()));
  };
  for (const TraceReportDevice& d : setup_.drives) check(d);
  if (setup_.imu) check(*setup_.imu);
  s_ = std::make_unique<State>(setup_);
}

TraceReportBuilder::~TraceReportBuilder() = default;
TraceReportBuilder::TraceReportBuilder(TraceReportBuilder&&) noexcept = default;
TraceReportBuilder& TraceReportBuilder::operator=(TraceReportBuilder&&) noexcept = default;

void TraceReportBuilder::add(const CandumpLog& log) {
  State& st = *s_;
  st.entries += log.entries.size();
  if (st.bus_of.size() != log.interfaces.size())
    st.bus_of = buses_of_interfaces(log.interfaces, st.names);
  const std::size_t drives = setup_.drives.size();
  const bool imu = setup_.imu.has_value();
  for (const LogEntry& e : log.entries) {
    if (e.kind != LogEntry::Kind::kFrame) continue;
    ++st.frames;
    const std::int64_t t = e.t_ns();
    if (st.t0 < 0) st.t0 = t;
    st.t_last = std::max(st.t_last, t);
    const std::size_t b = e.iface < st.bus_of.size() ? st.bus_of[e.iface] : st.buses.size();
    if (b >= st.buses.size()) {
      ++st.unknown_ifaces;
      continue;
    }
    State::Bus& bus = st.buses[b];
    const CanFrame& f = e.frame;
    ++bus.r.frames;
    // Bus load per window (a frame before the bus's first one or days after it: in none).
    bus.load_windows.add(t, bus.wire(f));
    if (f.error()) {
      ++bus.r.error_frames;
      const ErrorFrameInfo info = decode_error_frame(f);
      if (worse(info.condition, bus.r.worst)) bus.r.worst = info.condition;
      bus.r.errors.push_back({t, describe_error_frame(info)});
      continue;
    }
    const FrameKey k = directory_.lookup(b, f.id, f.extended());
    ++bus.r.roles[static_cast<std::size_t>(k.role)];
    State::Node* n = nullptr;
    if (k.device == kImuDevice) {
      if (imu) n = &st.nodes.back();
    } else if (k.device < drives) {
      n = &st.nodes[k.device];
    }
    switch (k.role) {
      case FrameRole::kSync: {
        ++bus.r.sync.frames;
        // Both stamps are in [0, INT64_MAX]: the difference cannot overflow (it is negative
        // when time steps back).
        if (bus.last_sync >= 0) bus.sync_intervals.add(t - bus.last_sync);
        bus.prev_sync = bus.last_sync;
        bus.last_sync = t;
        // Close the RPDO window.
        if (bus.window_mask != 0) {
          ++bus.r.rpdo_cycles;
          if (bus.window_mask != bus.expected_mask || bus.window_dup) {
            ++bus.r.split_cycles;
            std::string which;
            for (std::size_t j = 0; j < drives && j < 64; ++j)
              if ((bus.expected_mask >> j & 1U) != 0 && (bus.window_mask >> j & 1U) == 0)
                which += (which.empty() ? "" : ", ") + setup_.drives[j].name;
            bus.r.splits.push_back(
                {t, bus.window_dup ? "a setpoint twice in one SYNC window (split cycle)"
                                   : "setpoints of " + which + " missing from this SYNC window"});
          }
        }
        bus.window_mask = 0;
        bus.window_dup = false;
        break;
      }
      case FrameRole::kDriveRpdo1:
        if (k.device < 64) {
          const std::uint64_t bit = std::uint64_t{1} << k.device;
          if ((bus.window_mask & bit) != 0) bus.window_dup = true;
          bus.window_mask |= bit;
          bus.expected_mask |= bit;
        }
        break;
      case FrameRole::kDriveTpdo1: {
        co::DriveTpdo1 p;
        if (n == nullptr || co::decode_drive_tpdo1(f, p) != co::PdoStatus::kOk) {
          ++st.unmapped;
          break;
        }
        ++n->r.statuswords;
        const auto s = static_cast<int>(co::decode_statusword(p.statusword));
        if (s != n->last_state) {
          n->r.states.push_back({t, statusword_event(p.statusword, "TPDO1")});
          n->last_state = s;
        }
        // The latency from the later of the bus's last two SYNCs stamped at or before the
        // TPDO1, if less than T: a TPDO1 stamped before the SYNC that precedes it in the file
        // (time stepping back; a second SYNC producer's frame written ahead of it) is measured
        // from the one before, or not at all, never as a negative latency.
        const std::int64_t sync = t >= bus.last_sync ? bus.last_sync : bus.prev_sync;
        if (sync >= 0 && t >= sync && static_cast<double>(t - sync) < st.period_ns)
          n->latency.add(t - sync);
        break;
      }
      case FrameRole::kSdoResponse:
        // Expedited upload reply of 0x6041: 4x 41 60 00 <lo> <hi>.
        if (n != nullptr && f.len == 8 && (f.data[0] & 0xE3U) == 0x43U && f.data[1] == 0x41 &&
            f.data[2] == 0x60 && f.data[3] == 0) {
          const auto sw = static_cast<std::uint16_t>(f.data[4] | f.data[5] << 8U);
          const auto s = static_cast<int>(co::decode_statusword(sw));
          ++n->r.statuswords;
          if (s != n->last_state) {
            n->r.states.push_back({t, statusword_event(sw, "SDO")});
            n->last_state = s;
          }
        }
        break;
      case FrameRole::kSdoRequest:
        // Expedited download of 0x1017 (2 bytes: 2B 17 10 00 <lo> <hi>).
        if (n != nullptr && f.len == 8 && f.data[0] == 0x2B && f.data[1] == 0x17 &&
            f.data[2] == 0x10 && f.data[3] == 0)
          n->producer_ms = static_cast<std::uint32_t>(f.data[4] | f.data[5] << 8U);
        break;
      case FrameRole::kEmcy: {
        co::Emcy em;
        if (n != nullptr && co::decode_emcy(f, em) == co::EmcyStatus::kOk) {
          n->r.emcy.push_back({t, co::describe_emcy(em)});
        } else {
          ++st.unmapped;
        }
        break;
      }
      case FrameRole::kHeartbeat: {
        std::uint8_t node = 0;
        co::NmtState state{};
        if (n == nullptr || !co::decode_heartbeat(f, node, state)) {
          ++st.unmapped;
          break;
        }
        if (n->r.beats > 0) n->beat_gaps.add(t - n->last_beat);
        ++n->r.beats;
        n->last_beat = t;
        if (state != n->nmt) {
          n->r.nmt_states.push_back({t, std::string(co::to_string(state))});
          n->nmt = state;
        }
        break;
      }
      case FrameRole::kNmt: {
        co::NmtRequest r;
        if (co::decode_nmt(f, r)) {
          st.nmt.push_back(
              {t, std::string(co::to_string(r.command)) + " to " +
                      (r.node == 0 ? std::string("all nodes") : "node " + std::to_string(r.node)) +
                      " on " + setup_.buses[b].name});
        } else {
          ++st.unmapped;
        }
        break;
      }
      case FrameRole::kUnknown:
      case FrameRole::kMasterHeartbeat:
      case FrameRole::kDeviceOther:
      case FrameRole::kForeignNode: {
        std::uint8_t node = 0;
        co::NmtState state{};
        if (co::decode_heartbeat(f, node, state)) {
          if (node == setup_.master_node) {
            if (bus.master_last >= 0) bus.master_gaps.add(t - bus.master_last);
            bus.master_last = t;
            ++bus.r.master.beats;
          } else {
            ++st.foreign_heartbeats[{b, node}];
          }
          break;
        }
        ++st.unmapped;
        break;
      }
      default:
        break;
    }
  }
}

TraceReport TraceReportBuilder::finish() {
  State& st = *s_;
  TraceReport out;
  out.entries = st.entries;
  out.frames = st.frames;
  out.t0_ns = st.t0 < 0 ? 0 : st.t0;
  out.t_last_ns = st.t_last;
  out.unknown_interface_frames = st.unknown_ifaces;
  out.unmapped = st.unmapped;
  out.nmt = std::move(st.nmt);
  const auto period = static_cast<std::int64_t>(st.period_ns);

  for (State::Bus& bus : st.buses) {
    BusReport& r = bus.r;
    // SYNC period and jitter.
    const std::vector<ValueHistogram::Bin> sync = bus.sync_intervals.bins();
    SyncReport& s = r.sync;
    s.intervals = bus.sync_intervals.finish(sync);
    // |dt - T| as bins (ascending after the sort).
    std::vector<ValueHistogram::Bin> absdev;
    absdev.reserve(sync.size());
    for (const ValueHistogram::Bin& b : sync) {
      const std::int64_t d = minus_period(b.value, period);
      absdev.push_back({d < 0 ? -d : d, b.count, 0, 0});
    }
    std::sort(absdev.begin(), absdev.end(),
              [](const auto& a, const auto& b) { return a.value < b.value; });
    const std::uint64_t n = s.intervals.count;
    s.jitter_p50 = percentile(absdev, n, 0.5);
    s.jitter_p99 = percentile(absdev, n, 0.99);
    s.jitter_max = percentile(absdev, n, 1.0);
    // dt - T in 10 us bins, clamped to +-100 us.
    for (const ValueHistogram::Bin& b : sync) {
      const std::int64_t d = minus_period(b.value, period);
      const long bin =
          std::clamp(static_cast<long>(std::floor(static_cast<double>(d) /
                                                  static_cast<double>(SyncReport::kBinNs))),
                     -11L, 10L);
      s.histogram[static_cast<std::size_t>(bin + 11)] += b.count;
      if (static_cast<double>(b.value) < 0.5 * st.period_ns) s.fast += b.count;
    }
    s.second_producer = n != 0 && s.fast > n / 10;

    // Load: the last window is partial, its busy time over its own span (dropped when under
    // 10 ms, too short to say anything).
    LoadReport& l = r.load;
    l.windows = bus.load_windows.finish(LoadReport::kMinLastNs);
    l.start_ns = bus.load_windows.start_ns();
    l.outside = bus.load_windows.outside();
    l.before = bus.load_windows.before();
    if (!l.windows.empty()) {
      for (std::size_t i = 0; i < l.windows.size(); ++i) {
        l.mean += l.windows[i];
        if (l.windows[i] > l.max) {
          l.max = l.windows[i];
          l.max_window = i;
        }
      }
      l.mean /= static_cast<double>(l.windows.size());
    }

    // The master's heartbeat.
    r.master.gaps = bus.master_gaps.finish(bus.master_gaps.bins());
    r.master.too_fast = r.master.gaps.count != 0 && static_cast<double>(r.master.gaps.p50) * 1e-6 <
                                                        0.5 * setup_.master_heartbeat_ms;
    if (r.master.too_fast) out.second_master = true;
    out.buses.push_back(std::move(r));
  }

  for (State::Node& node : st.nodes) {
    NodeReport& r = node.r;
    r.latency = node.latency.finish(node.latency.bins());
    const std::vector<ValueHistogram::Bin> gaps = node.beat_gaps.bins();
    r.beat_gaps = node.beat_gaps.finish(gaps);
    r.expected_from_sdo = node.producer_ms != 0;
    r.expected_beat_ms =
        r.expected_from_sdo ? node.producer_ms : static_cast<double>(r.beat_gaps.p50) * 1e-6;
    for (const ValueHistogram::Bin& g : gaps)
      if (r.expected_beat_ms > 0 && static_cast<double>(g.value) * 1e-6 > 1.5 * r.expected_beat_ms)
        r.late_beats += g.count;
    out.nodes.push_back(std::move(r));
  }

  for (const auto& [key, count] : st.foreign_heartbeats) {
    out.foreign_heartbeats.push_back({key.first, key.second, count});
    out.second_master = true;
  }
  s_ = std::make_unique<State>(setup_);
  return out;
}

}  // namespace ilcan::drivers
