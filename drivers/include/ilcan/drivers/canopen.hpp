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
inline constexpr std::uint16_t kErrorRegister = 0x1001;        //!< U8
inline constexpr std::uint16_t kConsumerHeartbeat = 0x1016;    //!< U32 array: node<<16 | ms
inline constexpr std::uint16_t kProducerHeartbeat = 0x1017;    //!< U16 [ms]
inline constexpr std::uint16_t kIdentity = 0x1018;             //!< record: vendor, product, ...
inline constexpr std::uint16_t kRpdoComm = 0x1400;             //!< + n-1: COB-ID (sub 1), type (sub 2)
inline constexpr std::uint16_t kRpdoMapping = 0x1600;          //!< + n-1: count (sub 0), entries
inline constexpr std::uint16_t kTpdoComm = 0x1800;             //!< + n-1
inline constexpr std::uint16_t kTpdoMapping = 0x1A00;          //!< + n-1
inline constexpr std::uint16_t kControlword = 0x6040;          //!< U16
inline constexpr std::uint16_t kStatusword = 0x6041;           //!< U16
inline constexpr std::uint16_t kQuickStopOption = 0x605A;      //!< I16
inline constexpr std::uint16_t kModesOfOperation = 0x6060;     //!< I8
inline constexpr std::uint16_t kModesOfOperationDisplay = 0x6061;  //!< I8
inline constexpr std::uint16_t kPositionActual = 0x6064;       //!< I32 [counts]
inline constexpr std::uint16_t kFollowingErrorWindow = 0x6065; //!< U32 [counts]
inline constexpr std::uint16_t kVelocityActual = 0x606C;       //!< I32 [counts/s]
inline constexpr std::uint16_t kTargetTorque = 0x6071;         //!< I16 [0.1 % of rated]
inline constexpr std::uint16_t kMaxTorque = 0x6072;            //!< U16 [0.1 % of rated]
inline constexpr std::uint16_t kRatedTorque = 0x6076;          //!< U32 [mNm]
inline constexpr std::uint16_t kTorqueActual = 0x6077;         //!< I16 [0.1 % of rated]
inline constexpr std::int8_t kModeCyclicSyncTorque = 10;       //!< CST, CiA 402

//! A PDO mapping entry as stored in 0x16xx/0x1Axx: index<<16 | subindex<<8 | bit length.
[[nodiscard]] constexpr std::uint32_t mapping_entry(std::uint16_t index, std::uint8_t sub,
                                                    std::uint8_t bits) noexcept {
  return (static_cast<std::uint32_t>(index) << 16) | (static_cast<std::uint32_t>(sub) << 8) | bits;
}
//! Bit 31 of a PDO COB-ID entry: PDO not valid (disabled).
inline constexpr std::uint32_t kPdoInvalid = 0x80000000U;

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
//! Common SDO abort codes (CiA 301 table 22).
enum SdoAbort : std::uint32_t {
  kAbortToggle = 0x05030000,
  kAbortTimeout = 0x05040000,
  kAbortCommand = 0x05040001,
  kAbortUnsupported = 0x06010000,
  kAbortWriteOnly = 0x06010001,
  kAbortReadOnly = 0x06010002,
  kAbortNoObject = 0x06020000,
  kAbortMapping = 0x06040041,
  kAbortMappingLength = 0x06040042,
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
