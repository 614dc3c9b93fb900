// CANopen (CiA 301) and CiA 402 vocabulary shared by the master (drivers/) and the device
// emulators (sim/): COB-IDs of the predefined connection set, object indices, NMT commands,
// SDO command specifiers, CiA 402 statusword states and controlword commands (facts.md).
#pragma once

#include <cstdint>
#include <string_view>

namespace ilcan::drivers::canopen {

// --- COB-IDs of the predefined connection set (11-bit) ------------------------------------
inline constexpr std::uint32_t kNmtId = 0x000;   //!< NMT command (master → all)
inline constexpr std::uint32_t kSyncId = 0x080;  //!< SYNC
[[nodiscard]] constexpr std::uint32_t emcy_id(std::uint8_t node) noexcept { return 0x080U + node; }
//! TPDO1..4 (device → master), n = 1..4.
[[nodiscard]] constexpr std::uint32_t tpdo_id(int n, std::uint8_t node) noexcept {
  return 0x080U + 0x100U * static_cast<std::uint32_t>(n) + node;
}
//! RPDO1..4 (master → device), n = 1..4.
[[nodiscard]] constexpr std::uint32_t rpdo_id(int n, std::uint8_t node) noexcept {
  return 0x100U + 0x100U * static_cast<std::uint32_t>(n) + node;
}
[[nodiscard]] constexpr std::uint32_t sdo_tx_id(std::uint8_t node) noexcept { return 0x580U + node; }  //!< device → master
[[nodiscard]] constexpr std::uint32_t sdo_rx_id(std::uint8_t node) noexcept { return 0x600U + node; }  //!< master → device
[[nodiscard]] constexpr std::uint32_t heartbeat_id(std::uint8_t node) noexcept { return 0x700U + node; }
inline constexpr std::uint8_t kMinNodeId = 1;    //!< smallest CANopen node id
inline constexpr std::uint8_t kMaxNodeId = 127;  //!< largest CANopen node id
[[nodiscard]] constexpr bool valid_node_id(unsigned node) noexcept {
  return node >= kMinNodeId && node <= kMaxNodeId;
}
//! Largest SYNC counter overflow value (0x1019); the counter runs 1..overflow (CiA 301).
inline constexpr std::uint8_t kSyncCounterMax = 240;

// --- NMT ------------------------------------------------------------------------------------
//! NMT command specifiers (byte 0 of an NMT frame; byte 1 is the node, 0 = all).
enum class NmtCommand : std::uint8_t {
  kStart = 0x01,
  kStop = 0x02,
  kPreOperational = 0x80,
  kResetNode = 0x81,
  kResetCommunication = 0x82,
};
//! NMT states as a heartbeat reports them (byte 0 of a heartbeat frame).
enum class NmtState : std::uint8_t {
  kBootUp = 0x00,
  kStopped = 0x04,
  kOperational = 0x05,
  kPreOperational = 0x7F,
  kUnknown = 0xFF,  //!< not heard yet (not on the wire)
};
[[nodiscard]] constexpr std::string_view to_string(NmtState s) noexcept {
  switch (s) {
    case NmtState::kBootUp: return "boot-up";
    case NmtState::kStopped: return "stopped";
    case NmtState::kOperational: return "operational";
    case NmtState::kPreOperational: return "pre-operational";
    case NmtState::kUnknown: return "unknown";
  }
  return "invalid";
}

// --- Object dictionary indices --------------------------------------------------------------
inline constexpr std::uint16_t kDeviceType = 0x1000;            //!< U32: profile in bits 0..15
inline constexpr std::uint16_t kErrorRegister = 0x1001;        //!< U8
inline constexpr std::uint16_t kPredefinedErrorField = 0x1003;  //!< U32 array: error history
inline constexpr std::uint16_t kCommCyclePeriod = 0x1006;       //!< U32 [us]
inline constexpr std::uint16_t kConsumerHeartbeat = 0x1016;    //!< U32 array: node<<16 | ms
inline constexpr std::uint16_t kProducerHeartbeat = 0x1017;    //!< U16 [ms]
inline constexpr std::uint16_t kIdentity = 0x1018;             //!< record: vendor, product, ...
inline constexpr std::uint16_t kSyncCounterOverflow = 0x1019;   //!< U8: 0 = no counter, 2..240
inline constexpr std::uint16_t kRpdoComm = 0x1400;             //!< + n-1: COB-ID (sub 1), type (sub 2)
inline constexpr std::uint16_t kRpdoMapping = 0x1600;          //!< + n-1: count (sub 0), entries
inline constexpr std::uint16_t kTpdoComm = 0x1800;             //!< + n-1
inline constexpr std::uint16_t kTpdoMapping = 0x1A00;          //!< + n-1
inline constexpr std::uint16_t kErrorCode = 0x603F;         //!< U16: last drive error (EMCY code)
inline constexpr std::uint16_t kControlword = 0x6040;          //!< U16
inline constexpr std::uint16_t kStatusword = 0x6041;           //!< U16
inline constexpr std::uint16_t kAbortConnectionOption = 0x6007; //!< I16: 0 none, 1 fault, 2 disable voltage, 3 quick stop
inline constexpr std::uint16_t kQuickStopOption = 0x605A;      //!< I16
inline constexpr std::uint16_t kQuickStopDeceleration = 0x6085; //!< U32 [counts/s^2]
inline constexpr std::uint16_t kTorqueSlope = 0x6087;          //!< U32 [0.1 % of rated per s]
inline constexpr std::uint16_t kModesOfOperation = 0x6060;     //!< I8
inline constexpr std::uint16_t kModesOfOperationDisplay = 0x6061;  //!< I8
inline constexpr std::uint16_t kPositionActual = 0x6064;       //!< I32 [counts]
inline constexpr std::uint16_t kFollowingErrorWindow = 0x6065; //!< U32 [counts]
inline constexpr std::uint16_t kVelocityActual = 0x606C;       //!< I32 [counts/s]
inline constexpr std::uint16_t kTargetTorque = 0x6071;         //!< I16 [0.1 % of rated]
inline constexpr std::uint16_t kMaxTorque = 0x6072;            //!< U16 [0.1 % of rated]
inline constexpr std::uint16_t kRatedTorque = 0x6076;          //!< U32 [mNm]
inline constexpr std::uint16_t kTorqueActual = 0x6077;         //!< I16 [0.1 % of rated]
//! Interpolation time period: value U8 (sub 1) times 10^exponent I8 (sub 2) [s].
inline constexpr std::uint16_t kInterpolationPeriod = 0x60C2;
inline constexpr std::int8_t kModeCyclicSyncTorque = 10;       //!< CST, CiA 402

// End-effector IMU node (manufacturer-specific area 0x2000..0x5FFF; ilcan's own profile,
// implemented by sim/'s ImuNode).
inline constexpr std::uint16_t kImuAcceleration = 0x2100;   //!< I16 array, sub 1..3 = x, y, z
inline constexpr std::uint16_t kImuAngularRate = 0x2101;    //!< I16 array, sub 1..3 = x, y, z
inline constexpr std::uint16_t kImuSampleCounter = 0x2102;  //!< U16, +1 per sample (wraps)
//! REAL32 record: sub 1 accelerometer scale [mg/LSB], sub 2 gyroscope scale [deg/s per LSB].
inline constexpr std::uint16_t kImuScales = 0x2103;

//! A PDO mapping entry as stored in 0x16xx/0x1Axx: index<<16 | subindex<<8 | bit length.
[[nodiscard]] constexpr std::uint32_t mapping_entry(std::uint16_t index, std::uint8_t sub,
                                                    std::uint8_t bits) noexcept {
  return (static_cast<std::uint32_t>(index) << 16) | (static_cast<std::uint32_t>(sub) << 8) | bits;
}
//! Bit 31 of a PDO COB-ID entry: PDO not valid (disabled).
inline constexpr std::uint32_t kPdoInvalid = 0x80000000U;
//! Bit 30 of a TPDO COB-ID entry: no RTR allowed on this PDO.
inline constexpr std::uint32_t kPdoNoRtr = 0x40000000U;
//! Sub-indices of a PDO communication record (0x14xx / 0x18xx).
inline constexpr std::uint8_t kPdoCommCobId = 1;             //!< U32: COB-ID | flag bits
inline constexpr std::uint8_t kPdoCommTransmissionType = 2;  //!< U8
inline constexpr std::uint8_t kPdoCommInhibitTime = 3;       //!< U16 [100 us] (TPDO)
inline constexpr std::uint8_t kPdoCommEventTimer = 5;        //!< U16 [ms]
//! Transmission type 1: a TPDO is sent after every SYNC; an RPDO (any of 0..240) takes effect
//! at the next SYNC.
inline constexpr std::uint8_t kTransmissionSync = 1;
inline constexpr std::uint8_t kTransmissionSyncMax = 240;      //!< 1..240: every n-th SYNC
inline constexpr std::uint8_t kTransmissionEventDevice = 255;  //!< asynchronous (device event)

// --- SDO (expedited and segmented) ----------------------------------------------------------
//! Client command specifiers (bits 7..5 of byte 0, master → device).
enum SdoClientCommand : std::uint8_t {
  kCcsDownloadSegment = 0,
  kCcsInitiateDownload = 1,
  kCcsInitiateUpload = 2,
  kCcsUploadSegment = 3,
  kCcsAbort = 4,
};
//! Server command specifiers (bits 7..5 of byte 0, device → master).
enum SdoServerCommand : std::uint8_t {
  kScsUploadSegment = 0,
  kScsDownloadSegment = 1,
  kScsInitiateUpload = 2,
  kScsInitiateDownload = 3,
  kScsAbort = 4,
};
//! Bits of byte 0 of an SDO frame besides the command specifier.
inline constexpr std::uint8_t kSdoExpedited = 0x02;      //!< e: initiate transfer is expedited
inline constexpr std::uint8_t kSdoSizeIndicated = 0x01;  //!< s: size (or n) is indicated
inline constexpr std::uint8_t kSdoToggle = 0x10;         //!< t: segment toggle bit
inline constexpr std::uint8_t kSdoLastSegment = 0x01;    //!< c: no more segments
inline constexpr std::uint8_t kSdoFrameLength = 8;       //!< every SDO frame carries 8 bytes
//! Command specifier of an SDO frame (bits 7..5 of byte 0).
[[nodiscard]] constexpr std::uint8_t sdo_cs(std::uint8_t byte0) noexcept {
  return static_cast<std::uint8_t>(byte0 >> 5);
}
//! Common SDO abort codes (CiA 301 table 22).
enum SdoAbort : std::uint32_t {
  kAbortToggle = 0x05030000,
  kAbortTimeout = 0x05040000,
  kAbortCommand = 0x05040001,
  kAbortOutOfMemory = 0x05040005,
  kAbortUnsupported = 0x06010000,
  kAbortWriteOnly = 0x06010001,
  kAbortReadOnly = 0x06010002,
  kAbortNoObject = 0x06020000,
  kAbortMapping = 0x06040041,
  kAbortMappingLength = 0x06040042,
  kAbortParamIncompatible = 0x06040043,
  kAbortHardware = 0x06060000,
  kAbortTypeLength = 0x06070010,
  kAbortTooLong = 0x06070012,
  kAbortTooShort = 0x06070013,
  kAbortNoSubindex = 0x06090011,
  kAbortValueRange = 0x06090030,
  kAbortValueHigh = 0x06090031,
  kAbortValueLow = 0x06090032,
  kAbortGeneral = 0x08000000,
  kAbortTransfer = 0x08000020,
  kAbortLocalControl = 0x08000021,
  kAbortDeviceState = 0x08000022,
};
//! Text of an abort code (CiA 301), "unknown abort code" otherwise.
[[nodiscard]] std::string_view sdo_abort_text(std::uint32_t code) noexcept;

// --- CiA 402 --------------------------------------------------------------------------------
//! Drive states decoded from the statusword.
enum class DriveState : std::uint8_t {
  kNotReadyToSwitchOn,
  kSwitchOnDisabled,
  kReadyToSwitchOn,
  kSwitchedOn,
  kOperationEnabled,
  kQuickStopActive,
  kFaultReactionActive,
  kFault,
};
[[nodiscard]] std::string_view to_string(DriveState s) noexcept;
//! Statusword → state (CiA 402 table: masks 0x4F / 0x6F).
[[nodiscard]] constexpr DriveState decode_statusword(std::uint16_t sw) noexcept {
  if ((sw & 0x4F) == 0x00) return DriveState::kNotReadyToSwitchOn;
  if ((sw & 0x4F) == 0x40) return DriveState::kSwitchOnDisabled;
  if ((sw & 0x6F) == 0x21) return DriveState::kReadyToSwitchOn;
  if ((sw & 0x6F) == 0x23) return DriveState::kSwitchedOn;
  if ((sw & 0x6F) == 0x27) return DriveState::kOperationEnabled;
  if ((sw & 0x6F) == 0x07) return DriveState::kQuickStopActive;
  if ((sw & 0x4F) == 0x0F) return DriveState::kFaultReactionActive;
  if ((sw & 0x4F) == 0x08) return DriveState::kFault;
  return DriveState::kNotReadyToSwitchOn;
}
//! Statusword bits beyond the state.
enum StatuswordBit : std::uint16_t {
  kSwVoltageEnabled = 0x0010,
  kSwWarning = 0x0080,
  kSwRemote = 0x0200,
  kSwTargetReached = 0x0400,
  kSwInternalLimit = 0x0800,
  kSwDriveFollows = 0x1000,  //!< bit 12 in the cyclic synchronous modes: follows the command
};
//! Controlword commands (facts.md).
enum Controlword : std::uint16_t {
  kCwDisableVoltage = 0x0000,
  kCwQuickStop = 0x0002,
  kCwShutdown = 0x0006,
  kCwSwitchOn = 0x0007,
  kCwEnableOperation = 0x000F,
  kCwFaultReset = 0x0080,  //!< acts on the rising edge of bit 7
};

}  // namespace ilcan::drivers::canopen
