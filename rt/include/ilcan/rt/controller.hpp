// The controller of `ilcan-rt`: the cyclic part of the lifecycle (ARCHITECTURE.md) after the
// drives were booted over SDO (device_boot.hpp). Every cycle:
//   receive TPDOs/IMU (BusExchange) → supervise → compute → RPDOs + SYNC.
// Control law per joint j (decentralized, motor side):
//   u_j = clamp(PID(q̄_md,j − q_m,j) + τ_ff,j, ±torque limit),
// with q̄_md and τ_ff the table's sample (control/tables.hpp), sent as target torque in 0.1 %
// of the rated torque.
//
// Phases:
//   kEnabling   CiA 402 masters walk every drive to operation enabled; the command is already
//               the law at sample 0 (a drive ignores it until enabled; its brake holds the
//               arm). PIDs restart when the last drive is enabled. Timeout → immediate stop.
//   kSettling   hold sample 0 (reference and feedforward) for settle_cycles.
//   kPlaying    one table sample per cycle.
//   kHolding    after the last sample: hold the final reference for final_hold_cycles, then
//               a normal shutdown (as a controlled halt with no cause).
//   kHalting    controlled halt (supervisor.hpp): hold the motor positions the stop began at
//               with that sample's feedforward for halt_cycles; an immediate cause found
//               meanwhile (Supervisor::escalation) ends the halt at once with a quick stop.
//   kQuickStop  zero torque + quick stop on every drive until each is in quick stop active or
//               switch on disabled (or stop_timeout_cycles), then
//   kDisabling  disable voltage until every drive is switch on disabled (or the timeout), then
//               NMT stop to every node and
//   kDone       nothing more is sent. A stop is never silent: reason() says why.
// Deterministic: the output frames depend only on the received frames and their order (no
// clock is read inside cycle(); now_ns only stamps heartbeat supervision).
//
// Configure time: the constructor allocates and throws. cycle() and the requests are noexcept,
// allocation-free and lock-free.
#pragma once

#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "ilcan/config/robot_config.hpp"
#include "ilcan/control/pid.hpp"
#include "ilcan/control/table_player.hpp"
#include "ilcan/control/tables.hpp"
#include "ilcan/drivers/can_bus.hpp"
#include "ilcan/drivers/cia402.hpp"
#include "ilcan/rt/bus_exchange.hpp"
#include "ilcan/rt/supervisor.hpp"

namespace ilcan::rt {

enum class Phase : std::uint8_t {
  kEnabling,
  kSettling,
  kPlaying,
  kHolding,
  kHalting,
  kQuickStop,
  kDisabling,
  kDone,
};
[[nodiscard]] std::string_view to_string(Phase p) noexcept;

struct ControllerOptions {
  SupervisorOptions supervisor{};            //!< thresholds of the supervisor
  std::uint32_t heartbeat_timeout_ms = 300;  //!< consumer time per device (0: not watched)
  std::uint32_t enable_timeout_cycles = 2000;  //!< kEnabling may last this long [cycles]
  std::uint32_t settle_cycles = 200;         //!< hold sample 0 this long before playing [cycles]
  std::uint32_t final_hold_cycles = 300;     //!< hold the last sample this long [cycles]
  std::uint32_t halt_cycles = 100;           //!< controlled halt lasts this long [cycles]
  std::uint32_t stop_timeout_cycles = 200;   //!< kQuickStop / kDisabling wait at most [cycles]
};

//! What one cycle did (for telemetry and the caller's loop).
struct CycleInfo {
  std::uint64_t cycle = 0;        //!< index of this cycle
  Phase phase = Phase::kEnabling; //!< phase after this cycle
  std::size_t sample = 0;         //!< table sample applied (while settling/playing/holding)
  bool playing = false;           //!< the sample came from the running table
};

class Controller {
 public:
  //! Configure: checks the tables against the configuration (check_tables), sizes everything.
  //! bus: the controller's CanBus; bus_iface[i] = interface of configured bus i (identity when
  //! empty). The tables must outlive the controller.
  //! @throws control::TablesError or std::invalid_argument naming what is wrong.
  Controller(const config::RobotConfig& cfg, const control::Tables& tables, drivers::CanBus& bus,
             std::vector<std::size_t> bus_iface = {}, const ControllerOptions& options = {});

  //! Starts watching heartbeats from now_ns (call once, after the boot).
  void activate(std::int64_t now_ns) noexcept;
  //! One control cycle at now_ns [ns] (see the file comment).
  CycleInfo cycle(std::int64_t now_ns) noexcept;
  //! Overrun bookkeeping from the loop: consecutive overruns up to this cycle.
  void note_overruns(std::uint64_t consecutive) noexcept;
  //! Operator stop (SIGINT/SIGTERM): a controlled halt. Safe from a signal handler (an atomic).
  void request_stop(int signal_number = 0) noexcept {
    stop_signal_.store(signal_number > 0 ? signal_number : -1, std::memory_order_relaxed);
  }

  [[nodiscard]] Phase phase() const noexcept { return phase_; }
  [[nodiscard]] bool done() const noexcept { return phase_ == Phase::kDone; }
  //! The table played to its end and the robot was shut down normally (no stop cause).
  [[nodiscard]] bool completed() const noexcept { return completed_; }
  [[nodiscard]] const StopReason& reason() const noexcept { return supervisor_.reason(); }
  [[nodiscard]] const Supervisor& supervisor() const noexcept { return supervisor_; }
  [[nodiscard]] BusExchange& exchange() noexcept { return exchange_; }
  [[nodiscard]] const BusExchange& exchange() const noexcept { return exchange_; }
  [[nodiscard]] std::uint64_t cycles() const noexcept { return cycle_; }
  //! Cycle the table started playing at (sample 0 played), or -1.
  [[nodiscard]] std::int64_t play_start_cycle() const noexcept { return play_start_; }
  //! Motor position of joint j [rad] as last measured.
  [[nodiscard]] double position_rad(std::size_t j) const noexcept { return q_[j]; }
  //! Torque commanded to joint j in the last cycle [Nm].
  [[nodiscard]] double command_Nm(std::size_t j) const noexcept { return u_[j]; }
  //! Drive j's statusword as last received.
  [[nodiscard]] std::uint16_t statusword(std::size_t j) const noexcept {
    return exchange_.joint(j).statusword;
  }

 private:
  void measure() noexcept;
  void compute(std::span<const double> reference, std::span<const double> feedforward) noexcept;
  void send_nmt_stop() noexcept;
  void begin_stop() noexcept;

  const config::RobotConfig* cfg_;
  ControllerOptions options_;
  drivers::CanBus& bus_;
  std::vector<std::size_t> bus_iface_;
  BusExchange exchange_;
  Supervisor supervisor_;
  control::TablePlayer player_;
  std::size_t n_ = 0;
  double period_s_ = 1e-3;
  std::array<control::Pid, kMaxJoints> pid_{};
  std::array<drivers::canopen::Cia402Master, kMaxJoints> master_{};
  std::array<double, kMaxJoints> rad_per_count_{};
  std::array<double, kMaxJoints> torque_per_unit_{};  //!< [Nm per 0.1 % of rated]
  std::array<double, kMaxJoints> q_{};                //!< q_m [rad]
  std::array<double, kMaxJoints> qd_{};               //!< q̇_m [rad/s], Euler difference
  std::array<std::int32_t, kMaxJoints> last_counts_{};
  std::array<std::int64_t, kMaxJoints> turns_{};      //!< unwrapped I32 overflows
  std::array<bool, kMaxJoints> seen_{};
  std::array<std::uint64_t, kMaxJoints> seen_cycle_{};  //!< cycle of the last TPDO1
  std::array<bool, kMaxJoints> enabled_{};
  std::array<double, kMaxJoints> u_{};                //!< command [Nm]
  std::array<double, kMaxJoints> hold_ref_{};         //!< controlled halt reference [rad]
  std::array<double, kMaxJoints> hold_ff_{};          //!< controlled halt feedforward [Nm]
  std::array<double, kMaxJoints> last_ff_{};          //!< feedforward of the last law [Nm]
  std::array<JointCheck, kMaxJoints> checks_{};
  Phase phase_ = Phase::kEnabling;
  std::uint64_t cycle_ = 0;
  std::uint32_t phase_cycles_ = 0;
  std::int64_t play_start_ = -1;
  std::size_t sample_ = 0;
  bool completed_ = false;
  bool nonfinite_ = false;
  std::atomic<int> stop_signal_{0};
};

}  // namespace ilcan::rt
