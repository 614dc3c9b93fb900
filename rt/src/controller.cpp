// The cyclic controller of ilcan-rt (controller.hpp).
#include "ilcan/rt/controller.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>

#include "ilcan/drivers/canopen.hpp"
#include "ilcan/drivers/nmt.hpp"

namespace ilcan::rt {

namespace co = drivers::canopen;

std::string_view to_string(Phase p) noexcept {
  switch (p) {
    case Phase::kEnabling: return "enabling";
    case Phase::kSettling: return "settling";
    case Phase::kPlaying: return "playing";
    case Phase::kHolding: return "holding";
    case Phase::kHalting: return "halting";
    case Phase::kQuickStop: return "quick stop";
    case Phase::kDisabling: return "disabling";
    case Phase::kDone: return "done";
  }
  return "?";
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
    master_[j].enable();
  }
}

void Controller::activate(std::int64_t now_ns) noexcept { exchange_.arm_heartbeats(now_ns); }

void Controller::note_overruns(std::uint64_t consecutive) noexcept {
  if (phase_ < Phase::kQuickStop) supervisor_.check_overruns(cycle_, consecutive);
}

void Controller::measure() noexcept {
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
    // Over the cycles since the last TPDO: a TPDO lost on the bus must not double the speed.
    const auto dt_cycles = static_cast<double>(std::max<std::uint64_t>(1, cycle_ - seen_cycle_[j]));
    qd_[j] = seen_[j] ? (q - q_[j]) / (dt_cycles * period_s_) : 0.0;
    q_[j] = q;
    seen_[j] = true;
    seen_cycle_[j] = cycle_;
  }
}

void Controller::compute(std::span<const double> reference,
                         std::span<const double> feedforward) noexcept {
  for (std::size_t j = 0; j < n_; ++j) {
    u_[j] = pid_[j].step(reference[j], q_[j], feedforward[j]);
    last_ff_[j] = feedforward[j];
    if (pid_[j].status() == control::PidStatus::kNonFinite) nonfinite_ = true;
    checks_[j] = {reference[j], q_[j], qd_[j],
                  static_cast<double>(exchange_.joint(j).torque) * torque_per_unit_[j]};
  }
}

void Controller::begin_stop() noexcept {
  const StopReason& r = supervisor_.reason();
  if (r.category() == StopCategory::kControlled && enabled_[0] && phase_ <= Phase::kHolding &&
      phase_ != Phase::kEnabling) {
    for (std::size_t j = 0; j < n_; ++j) {
      hold_ref_[j] = q_[j];
      hold_ff_[j] = last_ff_[j];  // the sample's feedforward (gravity and all) at the stop
    }
    phase_ = Phase::kHalting;
  } else {
    for (auto& m : master_) m.quick_stop();
    phase_ = Phase::kQuickStop;
  }
  phase_cycles_ = 0;
}

void Controller::send_nmt_stop() noexcept {
  for (const std::size_t iface : bus_iface_)
    (void)drivers::canopen::send_nmt(bus_, iface, co::NmtCommand::kStop, co::kNmtAllNodes);
}

CycleInfo Controller::cycle(std::int64_t now_ns) noexcept {
  CycleInfo info;
  info.cycle = cycle_;
  if (phase_ == Phase::kDone) {
    info.phase = phase_;
    ++cycle_;
    return info;
  }
  exchange_.receive(now_ns);
  measure();
  if (phase_ < Phase::kQuickStop) {
    supervisor_.check_bus(cycle_, exchange_.events(), exchange_,
                          std::span<const bool>(enabled_.data(), n_));
    const int sig = stop_signal_.load(std::memory_order_relaxed);
    if (sig != 0)
      supervisor_.trip({StopCause::kOperator, kNoJoint, 0, sig > 0 ? double(sig) : 0.0, 0, cycle_});
  }
  ++phase_cycles_;

  // Phase transitions that do not depend on this cycle's law.
  if (phase_ == Phase::kEnabling) {
    bool all = true;
    for (std::size_t j = 0; j < n_; ++j) {
      if (!enabled_[j] && exchange_.joint(j).fresh &&
          co::decode_statusword(exchange_.joint(j).statusword) == co::DriveState::kOperationEnabled)
        enabled_[j] = true;
      all = all && enabled_[j];
    }
    if (all) {
      for (std::size_t j = 0; j < n_; ++j) pid_[j].reset();
      phase_ = Phase::kSettling;
      phase_cycles_ = 0;
    } else if (phase_cycles_ > options_.enable_timeout_cycles && !supervisor_.stopped()) {
      std::size_t j = 0;
      while (j < n_ && enabled_[j]) ++j;
      supervisor_.trip({StopCause::kEnableTimeout, static_cast<std::uint8_t>(j), 0,
                        static_cast<double>(exchange_.joint(j).statusword),
                        static_cast<double>(options_.enable_timeout_cycles), cycle_});
    }
  }
  if (supervisor_.stopped() && phase_ < Phase::kHalting) begin_stop();
  // Control lost during a controlled halt (supervisor.hpp, escalation): stop at once.
  if (phase_ == Phase::kHalting && supervisor_.escalation().stopped()) {
    for (auto& m : master_) m.quick_stop();
    phase_ = Phase::kQuickStop;
    phase_cycles_ = 0;
  }

  // The law.
  switch (phase_) {
    case Phase::kEnabling:
    case Phase::kSettling:
    case Phase::kPlaying:
    case Phase::kHolding: {
      if (phase_ == Phase::kSettling && phase_cycles_ > options_.settle_cycles) {
        player_.start();
        phase_ = Phase::kPlaying;
        phase_cycles_ = 0;
        play_start_ = static_cast<std::int64_t>(cycle_);
      }
      const control::TableSample s = player_.step();
      sample_ = s.index;
      info.sample = s.index;
      info.playing = phase_ == Phase::kPlaying || phase_ == Phase::kHolding;
      compute(s.reference_rad, s.feedforward_Nm);
      if (phase_ != Phase::kEnabling) supervisor_.check_control(cycle_, {checks_.data(), n_});
      if (nonfinite_) supervisor_.trip({StopCause::kNonFinite, kNoJoint, 0, 0, 0, cycle_});
      if (phase_ == Phase::kPlaying && s.status == control::PlayerStatus::kFinished) {
        phase_ = Phase::kHolding;
        phase_cycles_ = 0;
      } else if (phase_ == Phase::kHolding && phase_cycles_ > options_.final_hold_cycles) {
        completed_ = !supervisor_.stopped();
        for (auto& m : master_) m.quick_stop();
        for (std::size_t j = 0; j < n_; ++j) u_[j] = 0;
        phase_ = Phase::kQuickStop;
        phase_cycles_ = 0;
      }
      if (supervisor_.stopped() && phase_ < Phase::kHalting) {
        begin_stop();
        if (phase_ == Phase::kQuickStop) u_.fill(0.0);
      }
      break;
    }
    case Phase::kHalting:
      compute({hold_ref_.data(), n_}, {hold_ff_.data(), n_});
      if (phase_cycles_ > options_.halt_cycles || nonfinite_) {
        for (auto& m : master_) m.quick_stop();
        u_.fill(0.0);
        phase_ = Phase::kQuickStop;
        phase_cycles_ = 0;
      }
      break;
    case Phase::kQuickStop: {
      u_.fill(0.0);
      bool all = true;
      for (std::size_t j = 0; j < n_; ++j) {
        const co::DriveState s = co::decode_statusword(exchange_.joint(j).statusword);
        all = all && (s == co::DriveState::kQuickStopActive ||
                      s == co::DriveState::kSwitchOnDisabled || s == co::DriveState::kFault);
      }
      if (all || phase_cycles_ > options_.stop_timeout_cycles) {
        for (auto& m : master_) m.disable_voltage();
        phase_ = Phase::kDisabling;
        phase_cycles_ = 0;
      }
      break;
    }
    case Phase::kDisabling: {
      u_.fill(0.0);
      bool all = true;
      for (std::size_t j = 0; j < n_; ++j) {
        const co::DriveState s = co::decode_statusword(exchange_.joint(j).statusword);
        all = all && (s == co::DriveState::kSwitchOnDisabled || s == co::DriveState::kFault);
      }
      if (all || phase_cycles_ > options_.stop_timeout_cycles) {
        phase_ = Phase::kDone;
        send_nmt_stop();
        info.phase = phase_;
        ++cycle_;
        return info;
      }
      break;
    }
    case Phase::kDone:
      break;
  }

  for (std::size_t j = 0; j < n_; ++j) {
    const double units = std::clamp(std::round(u_[j] / torque_per_unit_[j]), -32767.0, 32767.0);
    exchange_.set_command(j, master_[j].step(exchange_.joint(j).statusword),
                          static_cast<std::int16_t>(units));
  }
  (void)exchange_.transmit();
  info.phase = phase_;
  ++cycle_;
  return info;
}

}  // namespace ilcan::rt
