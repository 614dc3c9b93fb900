// The master's side of one control cycle on the buses of a robot configuration: drain every
// received frame and sort it into per-joint and IMU feedback (TPDOs), heartbeats, EMCYs and
// error frames; then send, per bus as one batch, each drive's RPDO1 (controlword + target
// torque), the SYNC and — every heartbeat period — the master's own heartbeat (0x700 + master
// node, state operational), which every device consumes (0x1016) to stop itself when the master
// dies. Everything unusual becomes a BusEvent naming the device, the frame and what was
// expected, for the supervisor to act on. A SYNC, NMT, RPDO, SDO request or master heartbeat
// that is not the echo of our own transmission is a kForeignFrame: another master is on the bus.
//
// Configure time: the constructor allocates and throws. Cyclic: receive(), set_command(),
// transmit() and the observers are noexcept, allocation-free and lock-free (fixed arrays).
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "ilcan/config/robot_config.hpp"
#include "ilcan/drivers/can_bus.hpp"
#include "ilcan/drivers/heartbeat.hpp"
#include "ilcan/drivers/nmt.hpp"
#include "ilcan/rt/frame_directory.hpp"

namespace ilcan::rt {

inline constexpr std::size_t kMaxJoints = 6;   //!< joints on the real-time path (compile time)
inline constexpr std::size_t kMaxBuses = 8;    //!< buses one controller drives
inline constexpr std::size_t kMaxEvents = 64;  //!< events kept per cycle (more are counted)
inline constexpr std::size_t kRxBatch = 64;    //!< frames moved per receive call
inline constexpr std::size_t kMaxRxBatches = 16;  //!< receive calls per cycle at most (1024 frames)

//! What came from one drive this cycle.
struct JointFeedback {
  std::uint16_t statusword = 0;     //!< 0x6041
  std::int32_t position = 0;        //!< 0x6064 [counts]
  std::int16_t torque = 0;          //!< 0x6077 [0.1 % of rated torque]
  std::int32_t velocity = 0;        //!< 0x606C [counts/s] (when TPDO2 is mapped)
  std::int64_t t_ns = 0;            //!< receive time of the TPDO1 [ns]
  bool fresh = false;               //!< a TPDO1 arrived since the last receive()
  std::uint32_t missing_cycles = 0; //!< consecutive cycles without a TPDO1 [cycles]
};

//! What came from the IMU this cycle.
struct ImuFeedback {
  std::array<std::int16_t, 3> accel{};  //!< accelerometer [LSB]
  std::array<std::int16_t, 3> gyro{};   //!< gyroscope [LSB]
  std::uint16_t counter = 0;            //!< sample counter of the last accelerometer TPDO
  bool accel_fresh = false;             //!< accelerometer TPDO since the last receive()
  bool gyro_fresh = false;              //!< gyroscope TPDO since the last receive()
  std::uint32_t gaps = 0;               //!< samples missed so far (counter jumps)
  std::uint32_t repeats = 0;            //!< samples received again with the same counter
  bool seen = false;                    //!< any IMU sample yet
  std::uint32_t missing_cycles = 0;     //!< consecutive cycles without an accelerometer TPDO
};

//! Kinds of unusual things on the bus.
enum class BusEventKind : std::uint8_t {
  kHeartbeatLost,   //!< a device's heartbeat stopped (value: silent for [ms])
  kBootUp,          //!< a device (re)booted (its boot-up message)
  kNmtState,        //!< a device reports another NMT state (value: state, expected: operational)
  kEmcy,            //!< EMCY (value: error code, expected: error register)
  kPdoLength,       //!< a PDO of the wrong length (value: length, expected: mapped length)
  kUnknownFrame,    //!< a frame no configured device sends (id, value: length)
  kImuGap,          //!< IMU sample counter jumped (value: samples missed; 0: the same counter
                    //!< again, a repeated sample, not taken as new)
  kErrorFrame,      //!< an error frame (value: error classes, expected: ctrl<<16|tx<<8|rx)
  kTxRefused,       //!< the bus refused frames (value: BusStatus)
  kForeignFrame,    //!< a master's frame (SYNC, NMT, RPDO, SDO request, heartbeat) not ours
                    //!< (id, value: first data byte or -1)
};

//! One event.
struct BusEvent {
  BusEventKind kind = BusEventKind::kUnknownFrame;  //!< what
  std::uint8_t device = kNoDevice;                  //!< joint index, kImuDevice, kNoDevice
  std::uint8_t bus = 0;                             //!< bus index (configuration order)
  std::uint32_t id = 0;                             //!< CAN id of the frame
  std::int64_t value = 0;                           //!< found (see the kind)
  std::int64_t expected = 0;                        //!< expected (see the kind)
  std::uint64_t cycle = 0;                          //!< cycle it was seen in
};

//! A message for an event: "cycle 1200: joint j3 (node 3 on can0): heartbeat lost, silent
//! for 312 ms". Not for the real-time path.
[[nodiscard]] std::string describe(const BusEvent& e, const config::RobotConfig& cfg);

class BusExchange {
 public:
  //! bus: interface i of `bus` carries configured bus bus_iface[i] (identity when empty).
  //! heartbeat_timeout_ms: consumer time per device (0: not watched).
  //! @throws std::invalid_argument for more than kMaxJoints joints or kMaxBuses buses, an
  //! interface map of the wrong size, or an interface index the bus does not have.
  BusExchange(const config::RobotConfig& cfg, drivers::CanBus& bus,
              std::vector<std::size_t> bus_iface = {}, std::uint32_t heartbeat_timeout_ms = 0);

  //! Drains the bus: feedback, heartbeats, events. Call once per cycle before computing.
  void receive(std::int64_t now_ns) noexcept;
  //! Controlword and target torque [0.1 % of rated] joint j sends at the next transmit().
  void set_command(std::size_t j, std::uint16_t controlword, std::int16_t torque) noexcept;
  //! Sends every drive's RPDO1, then SYNC on every bus; ends the cycle. Refusals become events.
  drivers::BusStatus transmit() noexcept;

  //! Every frame receive() takes from the bus also goes to fn(ctx, frame) — the trace ring of
  //! the controller. fn must be noexcept and allocation-free; nullptr switches it off.
  void set_frame_observer(void (*fn)(void*, const drivers::RxFrame&) noexcept, void* ctx) noexcept {
    observer_ = fn;
    observer_ctx_ = ctx;
  }

  //! The master's heartbeat: 0x700 + node, sent on every bus at transmit() of every
  //! every_cycles-th cycle starting with the next one (0: none). Configure time.
  void set_master_heartbeat(std::uint8_t node, std::uint32_t every_cycles) noexcept {
    master_node_ = node;
    heartbeat_every_ = every_cycles;
  }

  //! Bus b is lost (bus-off, interface gone): transmit() sends nothing more on it, so its
  //! devices stop themselves on the master heartbeat they no longer get (0x1016 → 0x6007),
  //! also after a bus-off restart (restart-ms) brings the controller back. Frames it still
  //! delivers are received as before. Not undone during a run.
  void set_bus_lost(std::size_t b) noexcept {
    if (b < n_buses_) lost_[b] = true;
  }
  [[nodiscard]] bool bus_lost(std::size_t b) const noexcept { return b < n_buses_ && lost_[b]; }
  //! Configured bus of joint j.
  [[nodiscard]] std::size_t joint_bus(std::size_t j) const noexcept { return joint_bus_[j]; }
  //! Interface of configured bus b.
  [[nodiscard]] std::size_t iface_of_bus(std::size_t b) const noexcept { return iface_of_bus_[b]; }
  //! Configured buses.
  [[nodiscard]] std::size_t bus_count() const noexcept { return n_buses_; }

  //! Starts watching heartbeats from now (after boot), for devices that must be heard.
  void arm_heartbeats(std::int64_t now_ns) noexcept { heartbeats_.arm(now_ns); }
  //! Every watched device on a bus not lost has been heard at or after t_ns (poll time) or
  //! is already declared lost (then its kHeartbeatLost event was raised). True when none is
  //! watched.
  [[nodiscard]] bool heartbeats_heard_since(std::int64_t t_ns) const noexcept;

  [[nodiscard]] const JointFeedback& joint(std::size_t j) const noexcept { return joints_[j]; }
  [[nodiscard]] const ImuFeedback& imu() const noexcept { return imu_; }
  [[nodiscard]] std::size_t joint_count() const noexcept { return n_joints_; }
  //! Events of the last receive() and transmit().
  [[nodiscard]] std::span<const BusEvent> events() const noexcept { return {events_.data(), n_events_}; }
  //! Events that did not fit in the list, ever.
  [[nodiscard]] std::uint64_t events_dropped() const noexcept { return events_dropped_; }
  //! Events of the last receive() that did not fit in the list.
  [[nodiscard]] std::uint64_t events_dropped_last() const noexcept { return dropped_last_; }
  //! Frames the last transmit() could not send, and the status of the first refusal.
  [[nodiscard]] std::size_t refused_last() const noexcept { return refused_last_; }
  [[nodiscard]] drivers::BusStatus refusal_last() const noexcept { return refusal_last_; }
  //! Bus of the first refusal of the last transmit().
  [[nodiscard]] std::size_t refused_bus_last() const noexcept { return refused_bus_last_; }
  //! Master heartbeats sent, ever (one per bus per heartbeat period).
  [[nodiscard]] std::uint64_t heartbeats_sent() const noexcept { return heartbeats_sent_; }
  //! Cycles completed (transmit() calls).
  [[nodiscard]] std::uint64_t cycle() const noexcept { return cycle_; }
  //! Frames received and sent, ever.
  [[nodiscard]] std::uint64_t frames_received() const noexcept { return rx_count_; }
  [[nodiscard]] std::uint64_t frames_sent() const noexcept { return tx_count_; }

 private:
  void push(const BusEvent& e) noexcept;
  void on_frame(const drivers::RxFrame& rx, std::size_t cfg_bus) noexcept;

  drivers::CanBus& bus_;
  FrameDirectory directory_;
  void (*observer_)(void*, const drivers::RxFrame&) noexcept = nullptr;
  void* observer_ctx_ = nullptr;
  std::size_t n_joints_ = 0;
  std::size_t n_buses_ = 0;
  std::array<std::size_t, kMaxBuses> iface_of_bus_{};            // configured bus → iface
  std::array<std::size_t, 256> bus_of_iface_{};                  // iface → configured bus
  std::array<std::uint8_t, kMaxJoints> node_{};                  // joint → node id
  std::array<std::size_t, kMaxJoints> joint_bus_{};              // joint → configured bus
  std::array<bool, kMaxBuses> lost_{};                           // set_bus_lost()
  std::uint8_t imu_node_ = 0;
  std::size_t imu_bus_ = 0;
  bool has_imu_ = false;
  std::array<JointFeedback, kMaxJoints> joints_{};
  std::array<drivers::CanFrame, kMaxJoints> rpdo_{};
  //! Per bus: the frames of one cycle's batch (RPDOs of its drives, SYNC, heartbeat).
  std::array<std::array<drivers::CanFrame, kMaxJoints + 2>, kMaxBuses> batch_{};
  std::uint8_t master_node_ = 0;
  std::uint32_t heartbeat_every_ = 0;
  std::uint64_t heartbeats_sent_ = 0;
  std::uint64_t dropped_last_ = 0;
  std::size_t refused_last_ = 0;
  drivers::BusStatus refusal_last_ = drivers::BusStatus::kOk;
  std::size_t refused_bus_last_ = 0;
  ImuFeedback imu_{};
  drivers::canopen::HeartbeatConsumer heartbeats_;
  std::array<drivers::RxFrame, kRxBatch> rx_{};
  std::array<BusEvent, kMaxEvents> events_{};
  std::size_t n_events_ = 0;
  std::uint64_t events_dropped_ = 0;
  std::uint64_t cycle_ = 0;
  std::uint64_t rx_count_ = 0;
  std::uint64_t tx_count_ = 0;
};

}  // namespace ilcan::rt
