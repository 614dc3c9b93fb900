// The one frame vocabulary: which device and which message a frame on a bus is, given where the
// configured CANopen nodes are — the predefined connection set (CiA 301 §7.3.5) resolved
// against the node ids per bus. The real-time loop (rt::BusExchange), the trace → samples
// decoder (estimation) and the trace tools (ilcan trace decode / report) all classify with it.
//
// It knows nothing of robots: it is built from a plain list of (bus, node id, device index)
// — rt::make_frame_directory() builds it from a robot configuration. Built at configure time
// (one 2048-entry table per bus); lookup() is O(1), noexcept and allocation-free.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace ilcan::drivers {

//! What a frame is.
enum class FrameRole : std::uint8_t {
  kUnknown,          //!< no node-addressed COB-ID (TIME, LSS, node 0, 29-bit, bad bus)
  kNmt,              //!< NMT command (0x000)
  kSync,             //!< SYNC (0x080)
  kEmcy,             //!< EMCY of a device (0x080 + n)
  kDriveTpdo1,       //!< drive TPDO1: statusword, position, torque (0x180 + n)
  kDriveTpdo2,       //!< drive TPDO2: velocity (0x280 + n)
  kDriveRpdo1,       //!< drive RPDO1: controlword, target torque (0x200 + n)
  kImuAccel,         //!< IMU TPDO1: accelerometer + counter (0x180 + n)
  kImuGyro,          //!< IMU TPDO2: gyroscope + counter (0x280 + n)
  kSdoResponse,      //!< SDO device → master (0x580 + n)
  kSdoRequest,       //!< SDO master → device (0x600 + n)
  kHeartbeat,        //!< heartbeat / boot-up of a device (0x700 + n)
  kMasterHeartbeat,  //!< heartbeat with the master's node id (0x700 + master)
  kDeviceOther,      //!< another node-addressed COB-ID of a configured device (TPDO3, RPDO2,
                     //!< an IMU's RPDO, 0x680 + n, ...): not part of the exchange
  kForeignNode,      //!< a node-addressed COB-ID (0x080..0x77F, node 1..127) of a node id no
                     //!< device has on this bus; FrameKey::device: the device with that node id
                     //!< on another bus (a wrong bus), else kNoDevice
};

//! "SYNC", "TPDO1", "IMU_Accel", ... (the DBC's message names).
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

//! Where one configured device is.
struct DeviceNode {
  std::size_t bus = 0;                 //!< bus index (0-based, configuration order)
  std::uint8_t node = 0;               //!< CANopen node id 1..127
  std::uint8_t device = kNoDevice;     //!< joint index (< kImuDevice) or kImuDevice
};

class FrameDirectory {
 public:
  //! `buses` buses; the devices in order (a later one with the same node id on a bus wins);
  //! master_node: the master's node id (0: none), whose heartbeat is kMasterHeartbeat.
  //! @throws std::invalid_argument for more than 32 buses, a device on a bus >= buses, a node
  //! id outside 1..127 or a device index of kNoDevice (configure time).
  FrameDirectory(std::size_t buses, std::span<const DeviceNode> devices,
                 std::uint8_t master_node = 0);

  //! What an 11-bit frame with this id on bus index `bus` is; extended ids are kUnknown.
  [[nodiscard]] FrameKey lookup(std::size_t bus, std::uint32_t id, bool extended) const noexcept {
    if (extended || bus >= tables_.size() || id > 0x7FF) return {};
    return tables_[bus][id];
  }

  [[nodiscard]] std::size_t bus_count() const noexcept { return tables_.size(); }

 private:
  std::vector<std::array<FrameKey, 2048>> tables_;  // per bus: 11-bit id → key
};

//! Bus index of each interface of a trace: interfaces[i] equal to bus_names[b] is bus b (the
//! last such b), any other interface bus_names.size().
[[nodiscard]] std::vector<std::size_t> buses_of_interfaces(
    std::span<const std::string> interfaces, std::span<const std::string> bus_names);

}  // namespace ilcan::drivers
