// The end-effector IMU as a CANopen node on any CanBus: after each SYNC in operational it
// samples its ImuSource and sends
//   TPDO1 (0x180+n): accelerometer x, y, z I16 [LSB of accel_scale_mg] + sample counter U16
//   TPDO2 (0x280+n): gyroscope x, y, z I16 [LSB of gyro_scale_dps] + the same counter U16
// (8 bytes each, little endian; counts saturate at ±32767/−32768). The counter starts at 0 on
// every boot and goes up by one per SYNC in operational (wrapping at 2^16); a skipped sample
// uses up its number, so the master sees a gap.
//
// Dictionary (besides the communication objects; indices of canopen.hpp): 0x2100:01..03
// accelerometer I16 [LSB], 0x2101:01..03 gyroscope I16 [LSB], 0x2102:00 sample counter U16
// (all RO, mappable), 0x2103:01 accelerometer scale REAL32 [mg/LSB], 0x2103:02 gyroscope scale
// REAL32 [deg/s per LSB] (const). The TPDOs can be remapped over SDO like any CiA 301 device.
//
// Cyclic calls are noexcept and allocation-free; the constructor allocates and throws.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <string>

#include "ilcan/drivers/can_bus.hpp"
#include "ilcan/drivers/canopen.hpp"
#include "ilcan/sim/canopen_device.hpp"
#include "ilcan/sim/imu_source.hpp"

namespace ilcan::sim {

//! Configuration of the emulated IMU node.
struct ImuConfig {
  std::uint8_t node_id = 0x20;                  //!< node id 1..127
  std::size_t iface = 0;                        //!< interface of the CanBus the node uses
  std::uint16_t heartbeat_ms = 0;               //!< 0x1017 default [ms], 0 = off
  std::int64_t sdo_timeout_ns = 1'000'000'000;  //!< stalled segmented SDO timeout [ns]
  std::string device_name = "ilcan sim imu";    //!< 0x1008
  Identity identity{0x000004C1, 0x00000494, 0x00010000, 1};  //!< 0x1018 (made-up ids)
  double accel_scale_mg = 3.33;  //!< accelerometer [mg/LSB], > 0 (1 mg = 9.80665e-3 m/s^2)
  double gyro_scale_dps = 0.05;  //!< gyroscope [deg/s per LSB], > 0
};

//! Index of the scales record (sub 1 accelerometer [mg/LSB], sub 2 gyroscope [deg/s per LSB]).
inline constexpr std::uint16_t kImuScales = 0x2103;

//! The default IMU PDO mapping (canopen.hpp's IMU objects).
namespace imu_pdo {
namespace co = drivers::canopen;
inline constexpr std::uint32_t kTpdo1[] = {co::mapping_entry(co::kImuAcceleration, 1, 16),
                                           co::mapping_entry(co::kImuAcceleration, 2, 16),
                                           co::mapping_entry(co::kImuAcceleration, 3, 16),
                                           co::mapping_entry(co::kImuSampleCounter, 0, 16)};
inline constexpr std::uint32_t kTpdo2[] = {
    co::mapping_entry(co::kImuAngularRate, 1, 16), co::mapping_entry(co::kImuAngularRate, 2, 16),
    co::mapping_entry(co::kImuAngularRate, 3, 16), co::mapping_entry(co::kImuSampleCounter, 0, 16)};
}  // namespace imu_pdo

//! The emulated IMU node.
class ImuNode final : private DeviceApplication {
 public:
  //! source: the physics (not owned, must outlive the node); nullptr: a ConstantImuSource at
  //! rest, z up. @throws std::invalid_argument for a bad configuration.
  ImuNode(drivers::CanBus& bus, const ImuConfig& config, ImuSource* source = nullptr);
  ~ImuNode() override;
  ImuNode(const ImuNode&) = delete;
  ImuNode& operator=(const ImuNode&) = delete;

  //! Runs the node up to now_ns [ns] (see CanopenDevice::step).
  void step(std::int64_t now_ns) noexcept { device_.step(now_ns); }
  //! When the node next needs a step for a timer [ns] (kNever if none).
  [[nodiscard]] std::int64_t next_wakeup_ns() const noexcept { return device_.next_wakeup_ns(); }

  //! Counter the next sample will carry.
  [[nodiscard]] std::uint16_t counter() const noexcept { return counter_; }
  [[nodiscard]] NmtState nmt_state() const noexcept { return device_.nmt_state(); }
  [[nodiscard]] const ImuConfig& config() const noexcept { return config_; }
  [[nodiscard]] CanopenDevice& device() noexcept { return device_; }
  [[nodiscard]] ObjectDictionary& od() noexcept { return device_.od(); }

  //! Accelerometer reading of f [m/s^2] [LSB] (rounded, saturated).
  [[nodiscard]] std::int16_t accel_lsb(double f_m_s2) const noexcept;
  //! Gyroscope reading of w [rad/s] [LSB] (rounded, saturated).
  [[nodiscard]] std::int16_t gyro_lsb(double w_rad_s) const noexcept;

  // --- Fault injection ---------------------------------------------------------------------
  //! The next n samples are not sent (their counter values are used up: a gap).
  void skip_samples(std::uint32_t n) noexcept { skip_ += n; }
  //! Stops (true) or restarts sampling: while stopped no TPDO goes out and the counter stands.
  void set_stopped(bool stopped) noexcept { stopped_ = stopped; }
  //! Communication faults (mute, SDO silent, heartbeats stopped, TPDO length).
  [[nodiscard]] CommFaults& comm_faults() noexcept { return device_.faults(); }
  //! Powers the node off (silent) or on (boots at the next step).
  void set_power(bool on) noexcept { device_.set_power(on); }

 private:
  void reset_application(std::int64_t now_ns) noexcept override;
  void advance(std::int64_t /*now_ns*/) noexcept override {}
  bool before_tpdo(std::int64_t now_ns) noexcept override;

  ImuConfig config_;
  std::unique_ptr<ConstantImuSource> own_source_;
  ImuSource* source_;
  CanopenDevice device_;
  std::array<ObjectId, 3> accel_{};  //!< 0x2100:01..03
  std::array<ObjectId, 3> gyro_{};   //!< 0x2101:01..03
  ObjectId counter_obj_ = kNoObject;
  std::uint16_t counter_ = 0;  //!< counter of the next sample
  std::uint32_t skip_ = 0;     //!< samples still to skip
  bool stopped_ = false;       //!< sampling stopped
};

}  // namespace ilcan::sim
