// The cyclic controller of ilcan-rt (controller.hpp).
#include "ilcan/rt/controller.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>

#include "ilcan/drivers/canopen.hpp"
#include "ilcan/drivers/error_frame.hpp"
#include "ilcan/drivers/nmt.hpp"
#include "ilcan/rt/device_boot.hpp"

namespace ilcan::rt {

namespace co = drivers::canopen;

static_assert(std::atomic<int>::is_always_lock_free);
static_assert(std::atomic<std::uint32_t>::is_always_lock_free);

std::string_view to_string(Phase p) noexcept {
  switch (p) {
    case Phase::kEnabling: return "enabling";
    case Phase::kSettling: return "settling";
    case Phase::kPlaying: return "playing";
    case Phase::kHolding: return "holding";
    case Phase::kHalting: return "halting";
    case Phase::kDisableOperation: return "disable operation";
    case Phase::kQuickStop: return "quick stop";
    case Phase::kDisabling: return "disabling";
    case Phase::kDone: return "done";
  }
  return "?";
}

Phase next_phase(Phase p, const PhaseInputs& in) noexcept {
  const bool immediate = in.stop == StopCategory::kImmediate || in.escalated;
  const bool any_stop = in.stop != StopCategory::kNone;
  switch (p) {
    case Phase::kEnabling:
      if (any_stop) return Phase::kQuickStop;  // nothing holds yet: the drives' own stop
      return in.all_enabled ? Phase::kSettling : p;
    case Phase::kSettling:
    case Phase::kPlaying:
    case Phase::kHolding:
      if (immediate) return Phase::kQuickStop;
      if (any_stop) return Phase::kHalting;
      if (!in.phase_done) return p;
      return p == Phase::kSettling  ? Phase::kPlaying
             : p == Phase::kPlaying ? Phase::kHolding
                                    : Phase::kDisableOperation;
    case Phase::kHalting:
      if (in.escalated) return Phase::kQuickStop;
      return in.phase_done ? Phase::kDisableOperation : p;
    case Phase::kDisableOperation:
      if (immediate) return Phase::kQuickStop;
      return in.phase_done ? Phase::kDisabling : p;
    case Phase::kQuickStop:
      return in.phase_done || in.phase_timeout ? Phase::kDisabling : p;
    case Phase::kDisabling:
      return in.phase_done || in.phase_timeout ? Phase::kDone : p;
    case Phase::kDone:
      return p;
  }
  return Phase::kQuickStop;
}

std::uint64_t max_run_cycles(const ControllerOptions& o, std::uint64_t samples,
                             std::uint32_t control_period_us) noexcept {
  // The final hold waits for one heartbeat of each device, at most the consumer time.
  const std::uint64_t heartbeat_wait =
      (std::uint64_t{o.heartbeat_timeout_ms} * 1000 + std::max(1U, control_period_us) - 1) /
      std::max(1U, control_period_us);
  return samples + o.enable_timeout_cycles + o.settle_cycles + o.final_hold_cycles +
         heartbeat_wait + o.halt_cycles + 2ULL * o.stop_timeout_cycles +
         o.quick_stop_timeout_cycles + 100;
}

Controller::Controller(const config::RobotConfig& cfg, const control::Tables& tables,
                       drivers::CanBus& bus, std::vector<std::size_t> bus_iface,
                       const ControllerOptions& options)
    : cfg_(&cfg),
      options_(options),
      bus_(bus),
      bus_iface_(bus_iface),
      exchange_(cfg, bus, std::move(bus_iface), options.heartbeat_timeout_ms),
      supervisor_(cfg, options.supervisor),
      n_(cfg.joints.size()),
      period_s_(static_cast<double>(cfg.control_period_us) * 1e-6) {
  control::check_tables(tables, cfg);
  player_ = control::TablePlayer(tables.view());
  if (!player_.valid()) throw std::invalid_argument("controller: the tables are inconsistent");
  if (bus_iface_.empty())
    for (std::size_t b = 0; b < cfg.buses.size(); ++b) bus_iface_.push_back(b);
  for (std::size_t j = 0; j < n_; ++j) {
    const config::JointConfig& jc = cfg.joints[j];
    pid_[j] = control::Pid::for_joint(jc, period_s_);
    rad_per_count_[j] = 2.0 * std::numbers::pi / static_cast<double>(jc.encoder_counts);
    torque_per_unit_[j] = jc.rated_torque_Nm * 1e-3;
    ref0_[j] = tables.reference_rad[tables.at(0, j)];
    // master_[j] starts with target switch-on disabled: nothing is enabled before the start
    // check (enabling_step).
  }
  if (options_.master_heartbeat) {
    const std::uint32_t every = std::max<std::uint32_t>(
        1, static_cast<std::uint32_t>(std::lround(cfg.master.heartbeat_ms * 1000.0 /
                                                  static_cast<double>(cfg.control_period_us))));
    exchange_.set_master_heartbeat(cfg.master.node, every);
  }
}

void Controller::activate(std::int64_t now_ns) noexcept { exchange_.arm_heartbeats(now_ns); }

void Controller::note_overruns(std::uint64_t consecutive) noexcept {
  if (phase_ < Phase::kQuickStop) supervisor_.check_overruns(cycle_, consecutive);
}

void Controller::note_timing(bool overrun, std::uint64_t consecutive, double late_periods,
                             bool clock_error) noexcept {
  if (phase_ < Phase::kQuickStop)
    supervisor_.check_timing(cycle_, overrun, consecutive, late_periods, clock_error);
}

void Controller::measure(std::uint32_t periods) noexcept {
  periods_ += std::max<std::uint32_t>(1, periods);
  for (std::size_t j = 0; j < n_; ++j) {
    const JointFeedback& f = exchange_.joint(j);
    if (!f.fresh) continue;
    if (seen_[j]) {
      // Unwrap the I32 position: a step of more than half the range is an overflow.
      const std::int64_t d = static_cast<std::int64_t>(f.position) - last_counts_[j];
      if (d > (std::int64_t{1} << 31)) --turns_[j];
      if (d < -(std::int64_t{1} << 31)) ++turns_[j];
    }
    last_counts_[j] = f.position;
    const double q = static_cast<double>(static_cast<std::int64_t>(f.position) +
                                         turns_[j] * (std::int64_t{1} << 32)) *
                     rad_per_count_[j];
    // Over the periods since the last TPDO: a TPDO lost on the bus or a skipped period must
    // not double the speed.
    const auto dt = static_cast<double>(std::max<std::uint64_t>(1, periods_ - seen_period_[j]));
    qd_[j] = seen_[j] ? (q - q_[j]) / (dt * period_s_) : 0.0;
    q_[j] = q;
    seen_[j] = true;
    seen_period_[j] = periods_;
  }
}

void Controller::compute_joint(std::size_t j, double reference, double feedforward,
                               double periods) noexcept {
  u_[j] = pid_[j].step(reference, q_[j], feedforward, periods);
  last_ff_[j] = feedforward;
  if (pid_[j].status() == control::PidStatus::kNonFinite) nonfinite_ = true;
  const std::uint16_t sw = exchange_.joint(j).statusword;
  checks_[j] = {reference, q_[j], qd_[j],
                static_cast<double>(exchange_.joint(j).torque) * torque_per_unit_[j],
                pid_[j].saturated() || (sw & co::kSwInternalLimit) != 0};
}

void Controller::compute(std::span<const double> reference, std::span<const double> feedforward,
                         double periods) noexcept {
  for (std::size_t j = 0; j < n_; ++j) compute_joint(j, reference[j], feedforward[j], periods);
}

void Controller::send_nmt_stop() noexcept {
  for (std::size_t b = 0; b < bus_iface_.size(); ++b)
    if (!exchange_.bus_lost(b))
      (void)drivers::canopen::send_nmt(bus_, bus_iface_[b], co::NmtCommand::kStop,
                                       co::kNmtAllNodes);
}

// A bus-off error frame, or a send refused because the interface is down or gone: that bus
// is lost for the rest of the run (in any phase: a second bus may go while the first stops).
void Controller::note_lost_buses() noexcept {
  for (const BusEvent& e : exchange_.events()) {
    const bool off = e.kind == BusEventKind::kErrorFrame &&
                     (static_cast<std::uint64_t>(e.value) & drivers::kErrBusOff) != 0;
    const bool down = e.kind == BusEventKind::kTxRefused &&
                      e.value == static_cast<std::int64_t>(drivers::BusStatus::kDown);
    if (off || down) exchange_.set_bus_lost(e.bus);
  }
}

bool Controller::drives_in(bool (*ok)(co::DriveState)) const noexcept {
  for (std::size_t j = 0; j < n_; ++j) {
    if (exchange_.bus_lost(exchange_.joint_bus(j))) continue;  // unreachable: stops itself
    if (!ok(co::decode_statusword(exchange_.joint(j).statusword))) return false;
  }
  return true;
}

bool Controller::quick_stops_finished() const noexcept {
  for (std::size_t j = 0; j < n_; ++j) {
    if (exchange_.bus_lost(exchange_.joint_bus(j))) continue;  // unreachable: stops itself
    // Not heard from (its TPDO lost): its state cannot be waited for; it got the quick stop.
    if (exchange_.joint(j).missing_cycles > options_.supervisor.feedback_timeout_cycles)
      continue;
    const std::uint16_t sw = exchange_.joint(j).statusword;
    switch (co::decode_statusword(sw)) {
      case co::DriveState::kSwitchOnDisabled:
      case co::DriveState::kFault:
        continue;
      case co::DriveState::kQuickStopActive:
        // Halted (bit 10, believed only after it was seen clear in this quick stop: in CST its
        // meaning is the drive's own), still, or not stopping at all (its brake must take over).
        if (((sw & co::kSwTargetReached) != 0 && braking_seen_[j]) ||
            still_[j] >= kStandstillCycles || speeding_[j] >= kStandstillCycles)
          continue;
        return false;
      default:
        return false;
    }
  }
  return true;
}

void Controller::track_standstill() noexcept {
  for (std::size_t j = 0; j < n_; ++j) {
    const JointFeedback& f = exchange_.joint(j);
    if (!f.fresh) continue;
    if (co::decode_statusword(f.statusword) != co::DriveState::kQuickStopActive) {
      still_[j] = speeding_[j] = 0;  // only TPDOs that show the quick stop count
      continue;
    }
    if ((f.statusword & co::kSwTargetReached) == 0) braking_seen_[j] = true;
    const double speed = std::abs(qd_[j]);
    still_[j] = speed <= options_.standstill_rad_s ? still_[j] + 1 : 0;
    // Faster than when the stop began (by half again and 10 standstill speeds): the drive's
    // quick stop does not hold this joint (a falling link, a ramp that does not brake).
    const double limit = 1.5 * stop_speed_[j] + 10.0 * options_.standstill_rad_s;
    speeding_[j] = speed > limit ? speeding_[j] + 1 : 0;
  }
}

void Controller::supervise_bus() noexcept {
  // Also in the stop phases: what happens there (an EMCY, a bus-off, a heartbeat lost) is
  // recorded, so that a normal end it spoils is not reported completed. Only kEnabling to
  // kDisableOperation act on it (next_phase).
  if (phase_ == Phase::kDone) return;
  supervisor_.check_bus(cycle_, exchange_.events(), exchange_,
                        std::span<const bool>(enabled_.data(), n_));
  supervisor_.check_events_dropped(cycle_, exchange_.events_dropped_last());
  // Operator requests: the first is a controlled halt, a second one an immediate stop.
  const std::uint32_t requests = stop_requests_.load(std::memory_order_relaxed);
  if (requests != stops_handled_) {
    const int sig = stop_signal_.load(std::memory_order_relaxed);
    const double value = sig > 0 ? static_cast<double>(sig) : 0.0;
    if (stops_handled_ == 0)
      supervisor_.trip({StopCause::kOperator, kNoJoint, 0, value, 0, cycle_});
    if (requests >= 2)
      supervisor_.trip({StopCause::kOperatorImmediate, kNoJoint, 0, value, 0, cycle_});
    stops_handled_ = requests;
  }
}

void Controller::enabling_step() noexcept {
  if (!enable_requested_) {
    // The start check, once every drive has reported its position.
    for (std::size_t j = 0; j < n_; ++j)
      if (!seen_[j]) return;
    for (std::size_t j = 0; j < n_; ++j) {
      const double d = std::abs(q_[j] - ref0_[j]);
      const double tol = cfg_->joints[j].start_tolerance_rad;
      if (!(d <= tol)) {
        supervisor_.trip(
            {StopCause::kStartPosition, static_cast<std::uint8_t>(j), 0, d, tol, cycle_});
        return;
      }
    }
    for (std::size_t j = 0; j < n_; ++j) master_[j].enable();
    enable_requested_ = true;
    phase_cycles_ = 0;  // the enable timeout counts from the request
    return;
  }
  for (std::size_t j = 0; j < n_; ++j)
    if (!enabled_[j] && exchange_.joint(j).fresh &&
        co::decode_statusword(exchange_.joint(j).statusword) == co::DriveState::kOperationEnabled) {
      enabled_[j] = true;
      pid_[j].reset();  // this joint holds sample 0 from now on (law): a clean PID
    }
  if (phase_cycles_ > options_.enable_timeout_cycles) {
    std::size_t j = 0;
    while (j < n_ && enabled_[j]) ++j;
    if (j < n_)
      supervisor_.trip({StopCause::kEnableTimeout, static_cast<std::uint8_t>(j), 0,
                        static_cast<double>(exchange_.joint(j).statusword),
                        static_cast<double>(options_.enable_timeout_cycles), cycle_});
  }
}

// A command sent in cycle k takes effect at SYNC k and shows in the TPDO answering SYNC k+1,
// received in cycle k+2: a drive's state is judged only from then on.
constexpr std::uint32_t kCommandLatencyCycles = 3;

PhaseInputs Controller::inputs() const noexcept {
  PhaseInputs in;
  in.stop = supervisor_.reason().category();
  in.escalated = supervisor_.escalation().stopped();
  in.all_enabled = true;
  for (std::size_t j = 0; j < n_; ++j) in.all_enabled = in.all_enabled && enabled_[j];
  const bool answered = phase_cycles_ >= kCommandLatencyCycles;
  switch (phase_) {
    case Phase::kSettling: in.phase_done = phase_cycles_ > options_.settle_cycles; break;
    case Phase::kPlaying: in.phase_done = table_finished_; break;
    case Phase::kHolding:  // and every device heard after the hold's time (file comment)
      in.phase_done = phase_cycles_ > options_.final_hold_cycles &&
                      exchange_.heartbeats_heard_since(hold_over_ns_);
      break;
    case Phase::kHalting: in.phase_done = phase_cycles_ > options_.halt_cycles; break;
    case Phase::kDisableOperation:
      in.phase_done = answered && drives_in([](co::DriveState s) {
        return s == co::DriveState::kSwitchedOn || s == co::DriveState::kReadyToSwitchOn ||
               s == co::DriveState::kSwitchOnDisabled || s == co::DriveState::kFault;
      });
      break;
    case Phase::kQuickStop:
      in.phase_done = answered && quick_stops_finished();
      in.phase_timeout = phase_cycles_ > options_.quick_stop_timeout_cycles;
      break;
    case Phase::kDisabling:
      in.phase_done = answered && drives_in([](co::DriveState s) {
        return s == co::DriveState::kSwitchOnDisabled || s == co::DriveState::kFault;
      });
      in.phase_timeout = phase_cycles_ > options_.stop_timeout_cycles;
      break;
    case Phase::kEnabling:
    case Phase::kDone:
      break;
  }
  return in;
}

void Controller::enter(Phase next) noexcept {
  const Phase from = phase_;
  phase_ = next;
  phase_cycles_ = 0;
  switch (next) {
    case Phase::kSettling:  // each PID runs since its drive was enabled (enabling_step)
      break;
    case Phase::kPlaying:
      player_.start();
      play_start_ = static_cast<std::int64_t>(cycle_);
      break;
    case Phase::kHalting:
      for (std::size_t j = 0; j < n_; ++j) {
        hold_ref_[j] = q_[j];
        hold_ff_[j] = last_ff_[j];  // the sample's feedforward (gravity and all) at the stop
        pid_[j].rebase(hold_ref_[j] - q_[j]);
      }
      supervisor_.set_halting(true);
      break;
    case Phase::kDisableOperation:
      if (from == Phase::kHolding) {
        hold_done_ = true;
        for (std::size_t j = 0; j < n_; ++j) {
          hold_ref_[j] = checks_[j].reference_rad;  // the final reference, as held
          hold_ff_[j] = last_ff_[j];
        }
      }
      supervisor_.set_halting(false);
      enabled_.fill(false);  // we take them out of operation enabled ourselves now
      for (auto& m : master_) m.request(co::DriveTarget::kSwitchedOn);
      break;
    case Phase::kQuickStop:
      supervisor_.set_halting(false);
      enabled_.fill(false);
      still_.fill(0);
      speeding_.fill(0);
      braking_seen_.fill(false);
      for (std::size_t j = 0; j < n_; ++j) stop_speed_[j] = std::abs(qd_[j]);
      for (auto& m : master_) m.quick_stop();
      break;
    case Phase::kDisabling:
      for (auto& m : master_) m.disable_voltage();
      break;
    case Phase::kDone:
      // Every drive we can reach must have ended in switch on disabled: one in fault (its EMCY
      // lost) or still switched on after the timeout is named, and the run is not completed.
      for (std::size_t j = 0; j < n_; ++j) {
        if (exchange_.bus_lost(exchange_.joint_bus(j))) continue;  // stops itself
        const std::uint16_t sw = exchange_.joint(j).statusword;
        if (co::decode_statusword(sw) != co::DriveState::kSwitchOnDisabled)
          supervisor_.trip({StopCause::kEndState, static_cast<std::uint8_t>(j), 0,
                            static_cast<double>(sw), 0, cycle_});
      }
      completed_ = hold_done_ && !supervisor_.stopped();
      send_nmt_stop();
      break;
    case Phase::kEnabling:
    case Phase::kHolding:
      break;
  }
}

void Controller::law(double periods) noexcept {
  switch (phase_) {
    case Phase::kEnabling: {
      // Each drive holds sample 0 from the cycle it is seen enabled: its brake is released
      // then, and 0 Nm would let the joint fall while another drive is still on its way.
      const control::TableSample s = player_.step();  // not started: sample 0
      for (std::size_t j = 0; j < n_; ++j) {
        if (enabled_[j]) {
          compute_joint(j, s.reference_rad[j], s.feedforward_Nm[j], periods);
          continue;
        }
        u_[j] = 0.0;  // not enabled (yet): its brake holds, the drive takes no torque
        checks_[j] = {q_[j], q_[j], qd_[j],
                      static_cast<double>(exchange_.joint(j).torque) * torque_per_unit_[j],
                      false};
      }
      return;
    }
    case Phase::kQuickStop:
    case Phase::kDisabling:
    case Phase::kDone:
      u_.fill(0.0);
      return;
    case Phase::kSettling:
    case Phase::kPlaying:
    case Phase::kHolding: {
      const control::TableSample s = player_.step();
      sample_ = s.index;
      if (phase_ == Phase::kPlaying && s.status == control::PlayerStatus::kFinished)
        table_finished_ = true;
      compute(s.reference_rad, s.feedforward_Nm, periods);
      return;
    }
    case Phase::kHalting:
    case Phase::kDisableOperation:
      compute({hold_ref_.data(), n_}, {hold_ff_.data(), n_}, periods);
      return;
  }
}

CycleInfo Controller::cycle(std::int64_t now_ns, std::uint32_t periods) noexcept {
  CycleInfo info;
  info.cycle = cycle_;
  if (phase_ == Phase::kDone) {
    info.phase = phase_;
    ++cycle_;
    return info;
  }
  const double dt_periods = static_cast<double>(std::max<std::uint32_t>(1, periods));
  exchange_.receive(now_ns);
  note_lost_buses();
  measure(periods);
  supervise_bus();
  ++phase_cycles_;
  if (phase_ == Phase::kQuickStop) track_standstill();
  if (phase_ == Phase::kHolding && phase_cycles_ == options_.final_hold_cycles + 1)
    hold_over_ns_ = now_ns;
  if (phase_ == Phase::kEnabling) enabling_step();
  if (phase_ == Phase::kDisableOperation && phase_cycles_ > options_.stop_timeout_cycles) {
    std::size_t j = 0;
    while (j < n_ && co::decode_statusword(exchange_.joint(j).statusword) !=
                         co::DriveState::kOperationEnabled)
      ++j;
    supervisor_.trip({StopCause::kDisableTimeout, static_cast<std::uint8_t>(j < n_ ? j : 0), 0,
                      static_cast<double>(exchange_.joint(j < n_ ? j : 0).statusword),
                      static_cast<double>(options_.stop_timeout_cycles), cycle_});
  }

  // Phase changes before this cycle's law, then the law and its checks; a cause the checks
  // find changes the phase again in the same cycle, and the new phase's law is what is sent.
  for (int pass = 0; pass < 3; ++pass) {
    const Phase next = next_phase(phase_, inputs());
    if (next != phase_) enter(next);
    if (phase_ == Phase::kDone) {
      info.phase = phase_;
      ++cycle_;
      return info;
    }
    law(dt_periods);
    if ((phase_ == Phase::kEnabling && enable_requested_) ||
        (phase_ >= Phase::kSettling && phase_ <= Phase::kHalting)) {
      supervisor_.check_control(cycle_, {checks_.data(), n_});
      if (nonfinite_) supervisor_.trip({StopCause::kNonFinite, kNoJoint, 0, 0, 0, cycle_});
    }
    if (next_phase(phase_, inputs()) == phase_ || pass == 2) break;
    // Only a stop can change the phase here (the phase's own conditions were taken above):
    // redo the cycle's law in the phase the stop calls for. The PIDs stepped once already;
    // kHalting rebases them, kQuickStop sends zero torque.
    if (supervisor_.stopped()) continue;
    break;
  }
  if (phase_ == Phase::kSettling || phase_ == Phase::kPlaying || phase_ == Phase::kHolding) {
    info.sample = sample_;
    info.playing = phase_ != Phase::kSettling;
  }

  for (std::size_t j = 0; j < n_; ++j) {
    const double units = std::clamp(std::round(u_[j] / torque_per_unit_[j]), -32767.0, 32767.0);
    exchange_.set_command(j, master_[j].step(exchange_.joint(j).statusword),
                          static_cast<std::int16_t>(units));
  }
  if (cycle_ == 0 && options_.start_nodes) {
    const StartResult st = start_nodes(bus_, *cfg_, bus_iface_);
    if (st.refused > 0) {
      supervisor_.trip({StopCause::kBusDown, kNoJoint, static_cast<std::uint8_t>(st.bus),
                        static_cast<double>(st.status), 0, cycle_});
      if (st.status == drivers::BusStatus::kDown) exchange_.set_bus_lost(st.bus);
    }
  }
  (void)exchange_.transmit();
  note_lost_buses();
  // A refused send is seen in the cycle it happened (the next receive() starts a new list).
  if (phase_ < Phase::kQuickStop)
    supervisor_.check_transmit(cycle_, exchange_.refused_last(), exchange_.refusal_last(),
                               exchange_.refused_bus_last());
  info.phase = phase_;
  ++cycle_;
  return info;
}

}  // namespace ilcan::rt
