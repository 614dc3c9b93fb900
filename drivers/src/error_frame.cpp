#include "ilcan/drivers/error_frame.hpp"

#include <string>

namespace ilcan::drivers {

ErrorFrameInfo decode_error_frame(const CanFrame& f) noexcept {
  ErrorFrameInfo e;
  if (!f.error()) return e;
  e.classes = f.id & 0x1FFFFFFFU;
  e.ctrl = f.data[1];
  e.prot_type = f.data[2];
  e.prot_location = f.data[3];
  e.tx_errors = f.data[6];
  e.rx_errors = f.data[7];
  // Worst condition first. Counters follow ISO 11898-1: >= 128 passive, >= 96 warning.
  const unsigned worst = e.tx_errors > e.rx_errors ? e.tx_errors : e.rx_errors;
  if ((e.classes & kErrBusOff) != 0) {
    e.condition = BusCondition::kBusOff;
  } else if ((e.classes & kErrCrtl) != 0 && (e.ctrl & (kCtrlRxPassive | kCtrlTxPassive)) != 0) {
    e.condition = BusCondition::kErrorPassive;
  } else if ((e.classes & kErrCrtl) != 0 && (e.ctrl & (kCtrlRxWarning | kCtrlTxWarning)) != 0) {
    e.condition = BusCondition::kWarning;
  } else if ((e.classes & kErrRestarted) != 0 ||
             ((e.classes & kErrCrtl) != 0 && (e.ctrl & kCtrlActive) != 0)) {
    e.condition = BusCondition::kActive;
  } else if ((e.classes & kErrCnt) != 0 || worst > 0) {
    e.condition = worst >= 128 ? BusCondition::kErrorPassive
                  : worst >= 96 ? BusCondition::kWarning
                                : BusCondition::kActive;
  }
  return e;
}

std::string describe_error_frame(const ErrorFrameInfo& e) {
  static constexpr struct {
    std::uint32_t bit;
    const char* name;
  } kClasses[] = {{kErrTxTimeout, "tx-timeout"}, {kErrLostArb, "lost-arbitration"},
                  {kErrCrtl, "controller"},      {kErrProt, "protocol-violation"},
                  {kErrTrx, "transceiver"},      {kErrAck, "no-ack"},
                  {kErrBusOff, "bus-off"},       {kErrBusError, "bus-error"},
                  {kErrRestarted, "restarted"},  {kErrCnt, "counters"}};
  static constexpr struct {
    std::uint8_t bit;
    const char* name;
  } kCtrl[] = {{kCtrlRxOverflow, "rx-overflow"}, {kCtrlTxOverflow, "tx-overflow"},
               {kCtrlRxWarning, "rx-warning"},   {kCtrlTxWarning, "tx-warning"},
               {kCtrlRxPassive, "rx-passive"},   {kCtrlTxPassive, "tx-passive"},
               {kCtrlActive, "back-to-active"}};
  std::string s;
  for (const auto& c : kClasses) {
    if ((e.classes & c.bit) == 0) continue;
    if (!s.empty()) s += ',';
    s += c.name;
  }
  if (s.empty()) s = "no-class";
  if ((e.classes & kErrCrtl) != 0 && e.ctrl != 0) {
    s += " (";
    bool first = true;
    for (const auto& c : kCtrl) {
      if ((e.ctrl & c.bit) == 0) continue;
      if (!first) s += ',';
      s += c.name;
      first = false;
    }
    s += ')';
  }
  s += "; tx_err=" + std::to_string(e.tx_errors) + " rx_err=" + std::to_string(e.rx_errors);
  return s;
}

CanFrame make_error_frame(std::uint32_t classes, std::uint8_t ctrl, std::uint8_t tx_errors,
                          std::uint8_t rx_errors) noexcept {
  CanFrame f;
  f.flags = kError;
  f.id = classes & 0x1FFFFFFFU;
  f.len = 8;
  f.data[1] = ctrl;
  f.data[6] = tx_errors;
  f.data[7] = rx_errors;
  return f;
}

}  // namespace ilcan::drivers
