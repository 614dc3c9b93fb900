// Error frames: classes, controller status and counters decoded as Linux reports them.
#include <gtest/gtest.h>

#include "ilcan/drivers/error_frame.hpp"

using namespace ilcan::drivers;

namespace {

TEST(ErrorFrame, BusOffWithCountersAsCansendSendsIt) {
  // cansend vcan0 20000040#0000000000007F80
  CanFrame f = make_error_frame(kErrBusOff, 0, 0x7F, 0x80);
  const ErrorFrameInfo e = decode_error_frame(f);
  EXPECT_EQ(e.classes, kErrBusOff);
  EXPECT_EQ(e.tx_errors, 127);
  EXPECT_EQ(e.rx_errors, 128);
  EXPECT_EQ(e.condition, BusCondition::kBusOff);
  EXPECT_EQ(describe_error_frame(e), "bus-off; tx_err=127 rx_err=128");
}

TEST(ErrorFrame, ControllerPassiveAndWarning) {
  EXPECT_EQ(decode_error_frame(make_error_frame(kErrCrtl, kCtrlTxPassive, 130, 0)).condition,
            BusCondition::kErrorPassive);
  EXPECT_EQ(decode_error_frame(make_error_frame(kErrCrtl, kCtrlRxWarning, 0, 97)).condition,
            BusCondition::kWarning);
  EXPECT_EQ(decode_error_frame(make_error_frame(kErrRestarted, 0, 0, 0)).condition,
            BusCondition::kActive);
  const auto e = decode_error_frame(make_error_frame(kErrCrtl | kErrProt, kCtrlRxPassive, 1, 2));
  EXPECT_EQ(describe_error_frame(e),
            "controller,protocol-violation (rx-passive); tx_err=1 rx_err=2");
}

TEST(ErrorFrame, CountersAloneGiveTheIsoCondition) {
  EXPECT_EQ(decode_error_frame(make_error_frame(kErrCnt, 0, 128, 0)).condition,
            BusCondition::kErrorPassive);
  EXPECT_EQ(decode_error_frame(make_error_frame(kErrCnt, 0, 96, 0)).condition,
            BusCondition::kWarning);
  EXPECT_EQ(decode_error_frame(make_error_frame(kErrCnt, 0, 95, 3)).condition,
            BusCondition::kActive);
}

TEST(ErrorFrame, DataFrameDecodesToNothing) {
  CanFrame f;
  f.id = 0x40;
  f.len = 8;
  f.data[6] = 200;
  const ErrorFrameInfo e = decode_error_frame(f);
  EXPECT_EQ(e.classes, 0U);
  EXPECT_EQ(e.tx_errors, 0);
  EXPECT_EQ(e.condition, BusCondition::kUnknown);
}

}  // namespace
