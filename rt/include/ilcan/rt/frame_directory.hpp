// Which device and which message a frame on a bus is, for a robot configuration: the
// predefined connection set (CiA 301) resolved against the configured node ids. Built at
// configure time; lookup() is O(1), noexcept and allocation-free, so the real-time loop
// dispatches received frames with it and offline tools decode traces with it.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <string_view>
#include <vector>

#include "ilcan/config/robot_config.hpp"

namespace ilcan::rt {

//! What a frame is.
enum class FrameRole : std::uint8_t {
  kUnknown,     //!< not part of this configuration
  kNmt,         //!< NMT command (0x000)
  kSync,        //!< SYNC (0x080)
  kEmcy,        //!< EMCY of a device (0x080 + n)
  kDriveTpdo1,  //!< drive TPDO1: statusword, position, torque (0x180 + n)
  kDriveTpdo2,  //!< drive TPDO2: velocity (0x280 + n)
  kDriveRpdo1,  //!< drive RPDO1: controlword, target torque (0x200 + n)
  kImuAccel,    //!< IMU TPDO1: accelerometer + counter (0x180 + n)
  kImuGyro,     //!< IMU TPDO2: gyroscope + counter (0x280 + n)
  kSdoResponse, //!< SDO device → master (0x580 + n)
  kSdoRequest,  //!< SDO master → device (0x600 + n)
  kHeartbeat,   //!< heartbeat / boot-up (0x700 + n)
};

[[nodiscard]] std::string_view to_string(FrameRole r) noexcept;

//! Device index of the IMU in FrameKey::device (joints are 0..N-1).
inline constexpr std::uint8_t kImuDevice = 0xFE;
//! No device (NMT, SYNC, unknown).
inline constexpr std::uint8_t kNoDevice = 0xFF;

//! The answer of a lookup.
struct FrameKey {
  FrameRole role = FrameRole::kUnknown;  //!< what the frame is
  std::uint8_t device = kNoDevice;       //!< joint index, kImuDevice, or kNoDevice
};

class FrameDirectory {
 public:
  //! @throws std::invalid_argument for more than 32 buses (configure time).
  explicit FrameDirectory(const config::RobotConfig& cfg);

  //! What an 11-bit frame with this id on bus index `bus` is; extended ids are kUnknown.
  [[nodiscard]] FrameKey lookup(std::size_t bus, std::uint32_t id, bool extended) const noexcept;

  [[nodiscard]] std::size_t bus_count() const noexcept { return nodes_.size(); }

 private:
  // Per bus: node id → device (kNoDevice when no device has that id there).
  std::vector<std::array<std::uint8_t, 128>> nodes_;
};

}  // namespace ilcan::rt
