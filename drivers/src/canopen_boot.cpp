// Boot of CiA 402 drives and the IMU node over SDO (canopen_boot.hpp).
#include "ilcan/drivers/canopen_boot.hpp"

#include <algorithm>
#include <cmath>

#include "canopen_text.hpp"
#include "ilcan/drivers/heartbeat.hpp"
#include "ilcan/drivers/nmt.hpp"

namespace ilcan::drivers::canopen {
namespace {

constexpr std::uint32_t kProfileCia402 = 402;  //!< 0x1000 bits 0..15 of a CiA 402 device

constexpr bool in_fault(std::uint16_t sw) noexcept {
  const DriveState s = decode_statusword(sw);
  return s == DriveState::kFault || s == DriveState::kFaultReactionActive;
}

std::string statusword_text(std::uint16_t sw) {
  return detail::hex(sw, 4) + " (" + std::string(to_string(decode_statusword(sw))) + ")";
}

void check_node(SdoRunner& runner, std::size_t iface, std::uint8_t node, const char* who) {
  if (!valid_node_id(node))
    throw std::invalid_argument(std::string(who) + ": node id must be 1..127, found " +
                                std::to_string(node));
  if (iface >= runner.bus().interface_count())
    throw std::invalid_argument(std::string(who) + " (node " + std::to_string(node) +
                                "): interface " + std::to_string(iface) +
                                " does not exist on the bus");
}

void check_timeout(std::int64_t t, const char* what, std::uint8_t node) {
  if (t <= 0)
    throw std::invalid_argument("node " + std::to_string(node) + ": " + what +
                                " must be > 0 ns, found " + std::to_string(t));
}

std::uint16_t comm_index(bool transmit, std::uint16_t number) noexcept {
  return static_cast<std::uint16_t>(unsigned{transmit ? kTpdoComm : kRpdoComm} + number - 1U);
}
std::uint16_t mapping_index(bool transmit, std::uint16_t number) noexcept {
  return static_cast<std::uint16_t>(unsigned{transmit ? kTpdoMapping : kRpdoMapping} + number - 1U);
}

std::string pdo_name(bool transmit, std::uint16_t number) {
  return (transmit ? "TPDO" : "RPDO") + std::to_string(number);
}

// Writes value to index:sub and reads it back; a drive that stores something else is refused.
template <typename T>
void write_verified(SdoRunner& runner, std::size_t iface, std::uint8_t node, std::uint16_t index,
                    std::uint8_t sub, T value, std::int64_t to, const char* what) {
  runner.download_value<T>(iface, node, index, sub, value, to);
  const T back = runner.upload_value<T>(iface, node, index, sub, to);
  if (back != value)
    throw BootError(iface, node,
                    runner.node_name(iface, node) + ": " + what + " " + detail::hex(index, 4) +
                        ":" + detail::hex(sub, 2) + " reads " +
                        std::to_string(static_cast<std::int64_t>(back)) + " after writing " +
                        std::to_string(static_cast<std::int64_t>(value)) +
                        "; expected the value written (a safety setting the drive does not "
                        "keep)");
}

//! True for the aborts a drive answers for an object it does not have.
bool no_such_object(const SdoTransferError& e) noexcept {
  return e.error() == SdoError::kServerAbort &&
         (e.abort_code() == kAbortNoObject || e.abort_code() == kAbortNoSubindex);
}

//! Writes an optional object; a drive that lacks it gets a note instead of a failed boot.
template <typename T>
void write_optional(SdoRunner& runner, std::size_t iface, std::uint8_t node, std::uint16_t index,
                    std::uint8_t sub, T value, std::int64_t to, const char* what,
                    std::vector<std::string>& notes) {
  try {
    runner.download_value<T>(iface, node, index, sub, value, to);
  } catch (const SdoTransferError& e) {
    if (!no_such_object(e)) throw;
    notes.push_back(runner.node_name(iface, node) + ": " + detail::object(index, sub) + " " + what +
                    " not written: the drive has no such object (abort " +
                    detail::hex(e.abort_code(), 8) + ")");
  }
}

//! Sets the runner's SDO retries for a scope.
class RetryScope {
 public:
  RetryScope(SdoRunner& r, int n) : r_(r), old_(r.retries()) { r_.set_retries(n); }
  ~RetryScope() { r_.set_retries(old_); }
  RetryScope(const RetryScope&) = delete;
  RetryScope& operator=(const RetryScope&) = delete;

 private:
  SdoRunner& r_;
  int old_;
};

bool in_list(const std::vector<std::uint16_t>& v, std::uint16_t index) noexcept {
  return std::find(v.begin(), v.end(), index) != v.end();
}

std::string skipped_note(const std::string& who, std::uint16_t index, const char* what) {
  return who + ": " + detail::hex(index, 4) + " " + what + " skipped (drive profile)";
}

// The profile's writes, each checked against what the boot owns.
void profile_writes(SdoRunner& runner, std::size_t iface, std::uint8_t node,
                    const std::vector<SdoWrite>& writes, std::int64_t to) {
  for (const SdoWrite& w : writes) {
    const std::string where = runner.node_name(iface, node) + ": profile write " +
                              detail::object(w.index, w.sub);
    if (boot_writes_itself(w.index))
      throw std::invalid_argument(where + ": the boot writes this object itself from the "
                                          "configuration");
    switch (w.size) {
      case 1:
        runner.download_value<std::uint8_t>(iface, node, w.index, w.sub,
                                            static_cast<std::uint8_t>(w.value), to);
        break;
      case 2:
        runner.download_value<std::uint16_t>(iface, node, w.index, w.sub,
                                             static_cast<std::uint16_t>(w.value), to);
        break;
      case 4:
        runner.download_value<std::uint32_t>(iface, node, w.index, w.sub, w.value, to);
        break;
      default:
        throw std::invalid_argument(where + ": size must be 1, 2 or 4 bytes, found " +
                                    std::to_string(w.size));
    }
  }
}

[[noreturn]] void mismatch(SdoRunner& runner, std::size_t iface, std::uint8_t node,
                           std::uint16_t index, std::uint8_t sub, const std::string& what,
                           const std::string& expected, const std::string& read) {
  throw BootError(iface, node,
                  runner.node_name(iface, node) + ": " + detail::object(index, sub) + " " + what +
                      ": expected " + expected + " (configuration), read " + read);
}

// 0x1018:01/02 when expected.
void check_identity(SdoRunner& runner, std::size_t iface, std::uint8_t node,
                    const std::optional<std::uint32_t>& vendor,
                    const std::optional<std::uint32_t>& product, std::int64_t to) {
  if (vendor) {
    const auto v = runner.upload_value<std::uint32_t>(iface, node, kIdentity, 1, to);
    if (v != *vendor)
      mismatch(runner, iface, node, kIdentity, 1, "vendor id", detail::hex(*vendor, 8),
               detail::hex(v, 8));
  }
  if (product) {
    const auto v = runner.upload_value<std::uint32_t>(iface, node, kIdentity, 2, to);
    if (v != *product)
      mismatch(runner, iface, node, kIdentity, 2, "product code", detail::hex(*product, 8),
               detail::hex(v, 8));
  }
}

// An optional ratio object (0x608F, 0x6091: sub 1 over sub 2); nullopt when the drive lacks it.
std::optional<std::pair<std::uint32_t, std::uint32_t>> read_ratio(SdoRunner& runner,
                                                                  std::size_t iface,
                                                                  std::uint8_t node,
                                                                  std::uint16_t index,
                                                                  std::int64_t to) {
  try {
    const auto a = runner.upload_value<std::uint32_t>(iface, node, index, 1, to);
    const auto b = runner.upload_value<std::uint32_t>(iface, node, index, 2, to);
    return std::make_pair(a, b);
  } catch (const SdoTransferError& e) {
    if (!no_such_object(e)) throw;
    return std::nullopt;
  }
}

}  // namespace

void configure_master_consumer(SdoRunner& runner, std::size_t iface, std::uint8_t node,
                               std::uint8_t master_node, std::uint16_t consumer_ms,
                               std::int64_t to) {
  check_node(runner, iface, node, "configure_master_consumer");
  if (!valid_node_id(master_node) || master_node == node)
    throw std::invalid_argument(runner.node_name(iface, node) + ": master node id must be 1..127 "
                                "and not the device's own, found " +
                                std::to_string(master_node));
  if (consumer_ms == 0)
    throw std::invalid_argument(runner.node_name(iface, node) +
                                ": consumer heartbeat time must be > 0 ms");
  const std::uint32_t entry = (std::uint32_t{master_node} << 16) | consumer_ms;
  // Cleared first: CiA 301 refuses an entry whose node another entry already watches.
  runner.download_value<std::uint32_t>(iface, node, kConsumerHeartbeat, 1, 0, to);
  write_verified<std::uint32_t>(runner, iface, node, kConsumerHeartbeat, 1, entry, to,
                                "consumer heartbeat of the master");
}

std::pair<std::uint8_t, std::int8_t> interpolation_period(std::uint32_t period_us) {
  if (period_us == 0) throw std::invalid_argument("interpolation period must be > 0 us, found 0");
  std::uint32_t value = period_us;
  int exponent = -6;
  while (value % 10U == 0 && exponent < 0) {
    value /= 10U;
    ++exponent;
  }
  if (value > 255U)
    throw std::invalid_argument("interpolation period " + std::to_string(period_us) +
                                " us cannot be written as U8 x 10^exponent s (0x60C2)");
  return {static_cast<std::uint8_t>(value), static_cast<std::int8_t>(exponent)};
}

void configure_pdo(SdoRunner& runner, std::size_t iface, std::uint8_t node, const PdoConfig& pdo,
                   std::int64_t timeout_ns) {
  check_node(runner, iface, node, "configure_pdo");
  const std::string name =
      runner.node_name(iface, node) + ": " + pdo_name(pdo.transmit, pdo.number);
  if (pdo.number < 1 || pdo.number > 512)
    throw std::invalid_argument(name + ": PDO number must be 1..512");
  if (!pdo.mapping.valid())
    throw std::invalid_argument(name +
                                ": mapping must have at most 8 entries of 1..64 bits, 64 "
                                "bits in all; found " +
                                std::to_string(pdo.mapping.count) + " entries, " +
                                std::to_string(pdo.mapping.bits()) + " bits");
  std::uint32_t cob = pdo.cob_id;
  if (cob == 0) {
    if (pdo.number > 4)
      throw std::invalid_argument(name +
                                  ": the predefined connection set has PDO 1..4 only; "
                                  "give a COB-ID");
    cob = pdo.transmit ? tpdo_id(pdo.number, node) : rpdo_id(pdo.number, node);
  }
  if (cob > kStandardIdMask)
    throw std::invalid_argument(name + ": COB-ID must be an 11-bit id, found " +
                                detail::hex(cob, 8));
  const std::uint16_t comm = comm_index(pdo.transmit, pdo.number);
  const std::uint16_t map = mapping_index(pdo.transmit, pdo.number);
  // CiA 301 §7.5.2.35: bits 0..29 of a valid PDO's COB-ID do not change, not even in the write
  // that sets bit 31. So the PDO is made invalid with its own CAN-ID first; the new id goes in
  // only with the last write, which makes it valid again. Bit 30 (RTR not allowed) is kept as
  // the device has it: a device without RTR support refuses to clear it.
  const auto current =
      runner.upload_value<std::uint32_t>(iface, node, comm, kPdoCommCobId, timeout_ns);
  if ((current & kPdoInvalid) == 0)
    runner.download_value<std::uint32_t>(iface, node, comm, kPdoCommCobId, current | kPdoInvalid,
                                         timeout_ns);
  cob |= current & kPdoNoRtr;
  runner.download_value<std::uint8_t>(iface, node, map, 0, 0, timeout_ns);
  const auto entries = pdo.mapping.view();
  for (std::size_t i = 0; i < entries.size(); ++i)
    runner.download_value<std::uint32_t>(iface, node, map, static_cast<std::uint8_t>(i + 1),
                                         entries[i].mapping_value(), timeout_ns);
  runner.download_value<std::uint8_t>(iface, node, map, 0,
                                      static_cast<std::uint8_t>(entries.size()), timeout_ns);
  runner.download_value<std::uint8_t>(iface, node, comm, kPdoCommTransmissionType,
                                      pdo.transmission_type, timeout_ns);
  runner.download_value<std::uint32_t>(iface, node, comm, kPdoCommCobId, cob, timeout_ns);
}

bool disable_pdo(SdoRunner& runner, std::size_t iface, std::uint8_t node, bool transmit,
                 std::uint16_t number, std::int64_t timeout_ns) {
  check_node(runner, iface, node, "disable_pdo");
  const std::uint16_t comm = comm_index(transmit, number);
  std::uint32_t cob = 0;
  try {
    cob = runner.upload_value<std::uint32_t>(iface, node, comm, kPdoCommCobId, timeout_ns);
  } catch (const SdoTransferError& e) {
    if (e.error() == SdoError::kServerAbort &&
        (e.abort_code() == kAbortNoObject || e.abort_code() == kAbortNoSubindex))
      return false;
    throw;
  }
  if ((cob & kPdoInvalid) == 0)
    runner.download_value<std::uint32_t>(iface, node, comm, kPdoCommCobId, cob | kPdoInvalid,
                                         timeout_ns);
  return true;
}

void enter_pre_operational(SdoRunner& runner, std::size_t iface, std::uint8_t node, BootReset reset,
                           std::int64_t boot_up_timeout_ns) {
  check_node(runner, iface, node, "enter_pre_operational");
  if (reset == BootReset::kPreOperational) {
    runner.send_nmt(iface, NmtCommand::kPreOperational, node);
    return;
  }
  const NmtCommand cmd =
      reset == BootReset::kResetNode ? NmtCommand::kResetNode : NmtCommand::kResetCommunication;
  runner.send_nmt(iface, cmd, node);
  const auto boot_up = [iface, node](const RxFrame& rx) {
    std::uint8_t n = 0;
    NmtState s = NmtState::kUnknown;
    return !rx.tx_echo && rx.iface == iface && decode_heartbeat(rx.frame, n, s) && n == node &&
           s == NmtState::kBootUp;
  };
  if (!runner.wait_for(boot_up, boot_up_timeout_ns))
    throw BootError(iface, node,
                    runner.node_name(iface, node) + ": no boot-up message (" +
                        detail::hex(heartbeat_id(node), 3) + "#00) within " +
                        detail::ms(boot_up_timeout_ns) + " after NMT " +
                        std::string(to_string(cmd)));
}

bool boot_writes_itself(std::uint16_t index) noexcept {
  if (index >= 0x1400 && index <= 0x1BFF) return true;  // PDO communication and mapping
  switch (index) {
    case kDeviceType:
    case 0x1016:  // consumer heartbeat (the master's)
    case kProducerHeartbeat:
    case kAbortConnectionOption:
    case kControlword:
    case kQuickStopOption:
    case kModesOfOperation:
    case kFollowingErrorWindow:
    case kMaxTorque:
    case kQuickStopDeceleration:
    case kTorqueSlope:
    case kInterpolationPeriod:
      return true;
    default:
      return false;
  }
}

bool boot_may_skip(std::uint16_t index) noexcept {
  switch (index) {
    case kFollowingErrorWindow:
    case kQuickStopDeceleration:
    case kTorqueSlope:
    case 0x608F:  // position encoder resolution
    case 0x6091:  // gear ratio
    case kInterpolationPeriod:
      return true;
    default:
      return false;
  }
}

DriveBootInfo boot_drive(SdoRunner& runner, const DriveBootConfig& c) {
  check_node(runner, c.iface, c.node, "boot_drive");
  check_timeout(c.sdo_timeout_ns, "sdo_timeout_ns", c.node);
  check_timeout(c.boot_up_timeout_ns, "boot_up_timeout_ns", c.node);
  check_timeout(c.fault_reset_timeout_ns, "fault_reset_timeout_ns", c.node);
  const std::string who = runner.node_name(c.iface, c.node);
  if (c.max_torque_permille == 0)
    throw std::invalid_argument(who + ": max_torque_permille (0x6072) must be > 0, found 0");
  for (const std::uint16_t x : c.skip)
    if (!boot_may_skip(x))
      throw std::invalid_argument(who + ": skip " + detail::hex(x, 4) +
                                  ": not an object the boot may skip (0x6065, 0x6085, 0x6087, "
                                  "0x608F, 0x6091, 0x60C2)");
  std::optional<std::pair<std::uint8_t, std::int8_t>> ip;
  if (c.interpolation_period_us != 0 && !in_list(c.skip, kInterpolationPeriod))
    ip = interpolation_period(c.interpolation_period_us);
  const std::size_t emcy_before = runner.emcy_log().size();
  const std::int64_t to = c.sdo_timeout_ns;
  const auto last_emcy = [&]() -> std::optional<Emcy> {
    const auto& log = runner.emcy_log();
    for (std::size_t i = log.size(); i > emcy_before; --i)
      if (log[i - 1].first == c.iface && log[i - 1].second.node == c.node) return log[i - 1].second;
    return std::nullopt;
  };
  DriveBootInfo info;
  if (c.sdo_retries < 0)
    throw std::invalid_argument(who + ": sdo_retries must be >= 0, found " +
                                std::to_string(c.sdo_retries));
  const RetryScope retry(runner, c.sdo_retries);

  // (a) pre-operational
  enter_pre_operational(runner, c.iface, c.node, c.reset, c.boot_up_timeout_ns);

  // (h) a CiA 402 device: 0x1000 bits 0..15 = 402 (a node of another profile, a wrong node id)
  const auto device_type = runner.upload_value<std::uint32_t>(c.iface, c.node, kDeviceType, 0, to);
  if ((device_type & 0xFFFFU) != kProfileCia402)
    throw BootError(c.iface, c.node,
                    who + ": device type 0x1000:00 is " + detail::hex(device_type, 8) +
                        " (profile " + std::to_string(device_type & 0xFFFFU) +
                        "); expected profile 402 (CiA 402 drive) in bits 0..15");

  // (i) identity and scaling, before anything is written: a drive of another model, or one
  // whose torque or encoder scale differs from the configuration, would be driven wrongly.
  check_identity(runner, c.iface, c.node, c.vendor_id, c.product_code, to);
  if (c.rated_torque_mNm != 0) {
    const auto rated = runner.upload_value<std::uint32_t>(c.iface, c.node, kRatedTorque, 0, to);
    if (rated != c.rated_torque_mNm)
      mismatch(runner, c.iface, c.node, kRatedTorque, 0, "rated torque",
               std::to_string(c.rated_torque_mNm) + " mNm", std::to_string(rated) + " mNm");
  }
  if (c.encoder_counts_per_rev != 0 && !in_list(c.skip, 0x608F)) {
    if (const auto r = read_ratio(runner, c.iface, c.node, 0x608F, to)) {
      if (r->second == 0 ||
          std::uint64_t{r->first} != std::uint64_t{c.encoder_counts_per_rev} * r->second)
        mismatch(runner, c.iface, c.node, 0x608F, 1, "position encoder resolution",
                 std::to_string(c.encoder_counts_per_rev) + " increments per motor revolution",
                 std::to_string(r->first) + " increments per " + std::to_string(r->second) +
                     " revolution(s) (0x608F:02)");
    } else {
      info.notes.push_back(who + ": 0x608F position encoder resolution not checked: the drive "
                                 "has no such object");
    }
  }
  if (c.gear_ratio != 0 && !in_list(c.skip, 0x6091)) {
    if (const auto r = read_ratio(runner, c.iface, c.node, 0x6091, to)) {
      const double g = r->second == 0 ? 0.0 : static_cast<double>(r->first) / r->second;
      if (!(std::abs(g - c.gear_ratio) <= 1e-9 * c.gear_ratio)) {
        char expected[64];
        std::snprintf(expected, sizeof expected, "gear ratio %.9g", c.gear_ratio);
        mismatch(runner, c.iface, c.node, 0x6091, 1, "gear ratio", expected,
                 std::to_string(r->first) + " motor per " + std::to_string(r->second) +
                     " shaft revolution(s)");
      }
    } else {
      info.notes.push_back(who + ": 0x6091 gear ratio not checked: the drive has no such "
                                 "object");
    }
  }

  // (g) a drive in fault: one reset attempt
  std::uint16_t sw = runner.upload_value<std::uint16_t>(c.iface, c.node, kStatusword, 0, to);
  if (in_fault(sw)) {
    info.fault_statusword = sw;
    try {
      info.fault_error_code =
          runner.upload_value<std::uint16_t>(c.iface, c.node, kErrorCode, 0, to);
    } catch (const SdoTransferError&) {
      info.fault_error_code = 0;  // optional object; the statusword and EMCY still tell
    }
    runner.download_value<std::uint16_t>(c.iface, c.node, kControlword, 0, kCwDisableVoltage, to);
    runner.download_value<std::uint16_t>(c.iface, c.node, kControlword, 0, kCwFaultReset, to);
    const std::int64_t deadline = runner.now_ns() + c.fault_reset_timeout_ns;
    for (;;) {
      sw = runner.upload_value<std::uint16_t>(c.iface, c.node, kStatusword, 0, to);
      if (!in_fault(sw) || runner.now_ns() >= deadline) break;
      runner.wait(1'000'000);
    }
    if (in_fault(sw)) {
      std::string msg =
          who + ": drive in fault at boot, statusword " + statusword_text(info.fault_statusword);
      if (info.fault_error_code != 0)
        msg += ", error code 0x603F = " + detail::hex(info.fault_error_code, 4) + " " +
               std::string(emcy_code_text(info.fault_error_code));
      msg += "; one fault reset (controlword 0x0000 then 0x0080) did not clear it within " +
             detail::ms(c.fault_reset_timeout_ns) + ", statusword " + statusword_text(sw);
      if (auto e = last_emcy())
        msg += "; last EMCY: " + describe_emcy(*e);
      else
        msg += "; no EMCY received";
      throw BootError(c.iface, c.node, msg);
    }
    runner.download_value<std::uint16_t>(c.iface, c.node, kControlword, 0, kCwDisableVoltage, to);
    info.fault_was_reset = true;
    // Said, not silent: whoever stands at the arm learns that a drive came up in fault.
    std::string note =
        who + ": drive was in fault at boot, statusword " + statusword_text(info.fault_statusword);
    if (info.fault_error_code != 0)
      note += ", error code 0x603F = " + detail::hex(info.fault_error_code, 4) + " " +
              std::string(emcy_code_text(info.fault_error_code));
    note += "; one fault reset cleared it";
    info.notes.push_back(std::move(note));
  }
  info.statusword = sw;

  // (p) the drive profile's writes; the boot's own settings follow and win
  profile_writes(runner, c.iface, c.node, c.extra_writes, to);

  // (b) PDO mapping
  PdoConfig rpdo1{false, 1, kDriveRpdo1Mapping, c.transmission_type, 0};
  PdoConfig tpdo1{true, 1, kDriveTpdo1Mapping, c.transmission_type, 0};
  configure_pdo(runner, c.iface, c.node, rpdo1, to);
  configure_pdo(runner, c.iface, c.node, tpdo1, to);
  if (c.velocity_tpdo) {
    PdoConfig tpdo2{true, 2, kDriveTpdo2Mapping, c.transmission_type, 0};
    configure_pdo(runner, c.iface, c.node, tpdo2, to);
  }
  if (c.disable_unused_pdos) {
    for (std::uint16_t n = 2; n <= 4; ++n) disable_pdo(runner, c.iface, c.node, false, n, to);
    for (std::uint16_t n = c.velocity_tpdo ? 3 : 2; n <= 4; ++n)
      disable_pdo(runner, c.iface, c.node, true, n, to);
  }

  // (c) heartbeat; the drive's own watch of the master
  runner.download_value<std::uint16_t>(c.iface, c.node, kProducerHeartbeat, 0, c.heartbeat_ms, to);
  if (c.master_node != 0) {
    configure_master_consumer(runner, c.iface, c.node, c.master_node, c.consumer_ms, to);
    write_verified<std::int16_t>(runner, c.iface, c.node, kAbortConnectionOption, 0,
                                 c.abort_connection, to, "abort connection option");
  }
  if (c.rpdo_timeout_ms != 0) {
    try {
      write_verified<std::uint16_t>(runner, c.iface, c.node, kRpdoComm, kPdoCommEventTimer,
                                    c.rpdo_timeout_ms, to, "RPDO1 deadline (event timer)");
      info.rpdo_timeout_set = true;
    } catch (const SdoTransferError& e) {
      // Optional in CiA 301: a drive without RPDO deadline monitoring relies on 0x1016.
      if (!no_such_object(e)) throw;
      info.notes.push_back(who + ": 0x1400:05 RPDO1 deadline not written: the drive has no such "
                                 "object (abort " + detail::hex(e.abort_code(), 8) + ")");
    }
  }

  // (d) limits and the drive's own stop
  write_verified<std::uint16_t>(runner, c.iface, c.node, kMaxTorque, 0, c.max_torque_permille, to,
                                "max torque");
  if (in_list(c.skip, kFollowingErrorWindow))
    info.notes.push_back(skipped_note(who, kFollowingErrorWindow, "following error window"));
  else
    write_optional<std::uint32_t>(runner, c.iface, c.node, kFollowingErrorWindow, 0,
                                  c.following_error_window, to, "following error window",
                                  info.notes);
  write_verified<std::int16_t>(runner, c.iface, c.node, kQuickStopOption, 0, c.quick_stop_option,
                               to, "quick stop option");
  if (c.quick_stop_deceleration != 0 && in_list(c.skip, kQuickStopDeceleration))
    info.notes.push_back(skipped_note(who, kQuickStopDeceleration, "quick stop deceleration"));
  else if (c.quick_stop_deceleration != 0)
    write_verified<std::uint32_t>(runner, c.iface, c.node, kQuickStopDeceleration, 0,
                                  c.quick_stop_deceleration, to, "quick stop deceleration");
  if (c.torque_slope != 0 && in_list(c.skip, kTorqueSlope))
    info.notes.push_back(skipped_note(who, kTorqueSlope, "torque slope"));
  else if (c.torque_slope != 0)
    write_verified<std::uint32_t>(runner, c.iface, c.node, kTorqueSlope, 0, c.torque_slope, to,
                                  "torque slope");
  if (c.interpolation_period_us != 0 && !ip)
    info.notes.push_back(skipped_note(who, kInterpolationPeriod, "interpolation period"));
  if (ip) {
    const std::size_t before = info.notes.size();
    write_optional<std::uint8_t>(runner, c.iface, c.node, kInterpolationPeriod, 1, ip->first, to,
                                 "interpolation period value", info.notes);
    if (info.notes.size() == before)  // no 0x60C2 at all: sub 2 is absent too
      write_optional<std::int8_t>(runner, c.iface, c.node, kInterpolationPeriod, 2, ip->second,
                                  to, "interpolation period exponent", info.notes);
  }

  // (e) cyclic synchronous torque, verified
  runner.download_value<std::int8_t>(c.iface, c.node, kModesOfOperation, 0, kModeCyclicSyncTorque,
                                     to);
  const std::int64_t mode_deadline = runner.now_ns() + c.mode_verify_timeout_ns;
  for (;;) {
    info.mode_display =
        runner.upload_value<std::int8_t>(c.iface, c.node, kModesOfOperationDisplay, 0, to);
    if (info.mode_display == kModeCyclicSyncTorque || runner.now_ns() >= mode_deadline) break;
    // 1 ms polls at first, then 10 ms: a drive that takes seconds gets a few hundred reads.
    const std::int64_t waited = runner.now_ns() - (mode_deadline - c.mode_verify_timeout_ns);
    runner.wait(waited < 10'000'000 ? 1'000'000 : 10'000'000);
  }
  if (info.mode_display != kModeCyclicSyncTorque)
    throw BootError(c.iface, c.node,
                    who + ": mode of operation display 0x6061:00 is " +
                        std::to_string(info.mode_display) + " after writing " +
                        std::to_string(kModeCyclicSyncTorque) + " to 0x6060:00 and waiting " +
                        detail::ms(c.mode_verify_timeout_ns) +
                        " (mode_verify_timeout_ns); expected 10 (cyclic synchronous torque), "
                        "found " +
                        std::to_string(info.mode_display));

  // (f) rated torque
  info.rated_torque_mNm = runner.upload_value<std::uint32_t>(c.iface, c.node, kRatedTorque, 0, to);
  if (info.rated_torque_mNm == 0)
    throw BootError(c.iface, c.node,
                    who + ": rated torque 0x6076:00 is 0 mNm; expected > 0 (the torque scale)");
  info.last_emcy = last_emcy();
  return info;
}

void boot_imu(SdoRunner& runner, const ImuBootConfig& c) {
  check_node(runner, c.iface, c.node, "boot_imu");
  check_timeout(c.sdo_timeout_ns, "sdo_timeout_ns", c.node);
  check_timeout(c.boot_up_timeout_ns, "boot_up_timeout_ns", c.node);
  const std::int64_t to = c.sdo_timeout_ns;
  if (c.sdo_retries < 0)
    throw std::invalid_argument("boot_imu (node " + std::to_string(c.node) +
                                "): sdo_retries must be >= 0, found " +
                                std::to_string(c.sdo_retries));
  const RetryScope retry(runner, c.sdo_retries);
  enter_pre_operational(runner, c.iface, c.node, c.reset, c.boot_up_timeout_ns);
  check_identity(runner, c.iface, c.node, c.vendor_id, c.product_code, to);
  profile_writes(runner, c.iface, c.node, c.extra_writes, to);
  configure_pdo(runner, c.iface, c.node, {true, 1, kImuTpdo1Mapping, c.transmission_type, 0}, to);
  if (c.gyro_tpdo)
    configure_pdo(runner, c.iface, c.node, {true, 2, kImuTpdo2Mapping, c.transmission_type, 0}, to);
  if (c.disable_unused_pdos)
    for (std::uint16_t n = c.gyro_tpdo ? 3 : 2; n <= 4; ++n)
      disable_pdo(runner, c.iface, c.node, true, n, to);
  runner.download_value<std::uint16_t>(c.iface, c.node, kProducerHeartbeat, 0, c.heartbeat_ms, to);
  if (c.master_node != 0)
    configure_master_consumer(runner, c.iface, c.node, c.master_node, c.consumer_ms, to);
}

}  // namespace ilcan::drivers::canopen
