// EMCY codec and texts (emcy.hpp).
#include "ilcan/drivers/emcy.hpp"

#include <cstdio>

#include "canopen_text.hpp"

namespace ilcan::drivers::canopen {
namespace {

// Specific codes first; class (x000) and sub-class (xx00) codes double as fallbacks.
std::string_view known_text(std::uint16_t code) noexcept {
  switch (code) {
    case 0x0000:
      return "error reset or no error";
    case 0x1000:
      return "generic error";
    case 0x2000:
      return "current";
    case 0x2100:
      return "current, device input side";
    case 0x2200:
      return "current inside the device";
    case 0x2300:
      return "current, device output side";
    case 0x2310:
      return "over-current (continuous, device output side)";
    case 0x2320:
      return "short circuit or earth leakage (device output side)";
    case 0x2330:
      return "earth leakage (device output side)";
    case 0x2340:
      return "short circuit (device output side)";
    case 0x3000:
      return "voltage";
    case 0x3100:
      return "mains voltage";
    case 0x3110:
      return "mains over-voltage";
    case 0x3120:
      return "mains under-voltage";
    case 0x3130:
      return "mains phase failure";
    case 0x3200:
      return "voltage inside the device";
    case 0x3210:
      return "over-voltage (DC link)";
    case 0x3220:
      return "under-voltage (DC link)";
    case 0x3300:
      return "output voltage";
    case 0x4000:
      return "temperature";
    case 0x4100:
      return "ambient temperature";
    case 0x4200:
      return "device temperature";
    case 0x4210:
      return "over-temperature (device)";
    case 0x4220:
      return "under-temperature (device)";
    case 0x4300:
      return "drive temperature";
    case 0x4310:
      return "over-temperature (drive)";
    case 0x4320:
      return "under-temperature (drive)";
    case 0x4400:
      return "supply temperature";
    case 0x5000:
      return "device hardware";
    case 0x5100:
      return "device hardware: supply";
    case 0x5200:
      return "device hardware: control";
    case 0x5300:
      return "device hardware: operating unit";
    case 0x5400:
      return "device hardware: power section";
    case 0x5410:
      return "power section: output stages";
    case 0x5500:
      return "device hardware: data storage";
    case 0x5510:
      return "data storage: RAM error";
    case 0x5520:
      return "data storage: program memory (EPROM) error";
    case 0x5530:
      return "data storage: non-volatile data memory (EEPROM) error";
    case 0x6000:
      return "device software";
    case 0x6010:
      return "software reset by watchdog";
    case 0x6100:
      return "internal software";
    case 0x6200:
      return "user software";
    case 0x6300:
      return "data set";
    case 0x6310:
      return "loss of parameters";
    case 0x6320:
      return "parameter error";
    case 0x7000:
      return "additional modules";
    case 0x7100:
      return "power module";
    case 0x7110:
      return "brake chopper";
    case 0x7120:
      return "motor";
    case 0x7121:
      return "motor blocked";
    case 0x7300:
      return "sensor";
    case 0x7305:
      return "incremental sensor 1 (encoder) fault";
    case 0x7310:
      return "speed sensor";
    case 0x7320:
      return "position sensor";
    case 0x7500:
      return "communication module";
    case 0x8000:
      return "monitoring";
    case 0x8100:
      return "communication";
    case 0x8110:
      return "CAN overrun (objects lost)";
    case 0x8120:
      return "CAN in error passive mode";
    case 0x8130:
      return "life guard error or heartbeat error";
    case 0x8140:
      return "recovered from bus-off";
    case 0x8150:
      return "CAN-ID collision";
    case 0x8200:
      return "protocol error";
    case 0x8210:
      return "PDO not processed due to length error";
    case 0x8220:
      return "PDO length exceeded";
    case 0x8230:
      return "DAM MPDO not processed, destination object not available";
    case 0x8240:
      return "unexpected SYNC data length";
    case 0x8250:
      return "RPDO timeout";
    case 0x8300:
      return "torque control";
    case 0x8311:
      return "excess torque";
    case 0x8400:
      return "velocity controller";
    case 0x8500:
      return "position controller";
    case 0x8600:
      return "positioning controller";
    case 0x8611:
      return "following error";
    case 0x8612:
      return "reference limit";
    case 0x8700:
      return "sync controller";
    case 0x9000:
      return "external error";
    case 0xF000:
      return "additional functions";
    case 0xFF00:
      return "device-specific (manufacturer) error";
    default:
      return {};
  }
}

}  // namespace

EmcyStatus decode_emcy(const CanFrame& f, Emcy& out) noexcept {
  if (!is_emcy(f)) return EmcyStatus::kNotEmcy;
  if (f.len < 3) return EmcyStatus::kWrongLength;
  out.node = static_cast<std::uint8_t>(f.id - kSyncId);
  out.code = static_cast<std::uint16_t>(f.data[0] | (f.data[1] << 8));
  out.error_register = f.data[2];
  for (std::size_t i = 0; i < out.vendor.size(); ++i)
    out.vendor[i] = 3 + i < f.len ? f.data[3 + i] : std::uint8_t{0};
  return f.len >= 8 ? EmcyStatus::kOk : EmcyStatus::kShort;
}

CanFrame encode_emcy(const Emcy& e) noexcept {
  CanFrame f;
  f.id = emcy_id(e.node);
  f.len = 8;
  f.data[0] = static_cast<std::uint8_t>(e.code & 0xFFU);
  f.data[1] = static_cast<std::uint8_t>(e.code >> 8);
  f.data[2] = e.error_register;
  for (std::size_t i = 0; i < e.vendor.size(); ++i) f.data[3 + i] = e.vendor[i];
  return f;
}

std::string_view emcy_code_text(std::uint16_t code) noexcept {
  if (auto t = known_text(code); !t.empty()) return t;
  if (code < 0x1000U) return "unknown error code";  // 0x0001..0x0FFF are not assigned
  if ((code & 0xFF00U) == 0xFF00U) return known_text(0xFF00);
  if (auto t = known_text(static_cast<std::uint16_t>(code & 0xFFF0U)); !t.empty()) return t;
  if (auto t = known_text(static_cast<std::uint16_t>(code & 0xFF00U)); !t.empty()) return t;
  if (auto t = known_text(static_cast<std::uint16_t>(code & 0xF000U)); !t.empty()) return t;
  return "unknown error code";
}

std::string error_register_text(std::uint8_t reg) {
  static constexpr std::array<std::string_view, 8> kNames{
      "generic",       "current",        "voltage",        "temperature",
      "communication", "device profile", "reserved bit 6", "manufacturer"};
  if (reg == 0) return "none";
  std::string s;
  for (unsigned b = 0; b < 8; ++b) {
    if ((reg & (1U << b)) == 0) continue;
    if (!s.empty()) s += ", ";
    s += kNames[b];
  }
  return s;
}

std::string describe_emcy(const Emcy& e) {
  std::string s = "node " + std::to_string(e.node) + ": EMCY " + detail::hex(e.code, 4) + " " +
                  std::string(emcy_code_text(e.code)) + ", error register " +
                  detail::hex(e.error_register, 2) + " (" + error_register_text(e.error_register) +
                  ")";
  bool any = false;
  for (auto b : e.vendor) any = any || b != 0;
  if (any) {
    s += ", vendor";
    char buf[4];
    for (auto b : e.vendor) {
      std::snprintf(buf, sizeof buf, " %02X", static_cast<unsigned>(b));
      s += buf;
    }
  }
  return s;
}

}  // namespace ilcan::drivers::canopen
