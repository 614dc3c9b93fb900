// libFuzzer target: the SDO client's handling of server replies (a drive, or anything else on
// the bus, answering an upload or download with arbitrary frames, at arbitrary times).
// Contract: no crash or UB; an upload never reports more bytes than its buffer holds, nor data
// for a download; a finished transfer (done, aborted, timed out, failed) stays finished until
// the next start.
#include <array>
#include <cstddef>
#include <cstdint>
#include <string>

#include "fuzz_support.hpp"
#include "ilcan/drivers/sdo_client.hpp"

using ilcan::drivers::canopen::SdoStatus;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  ilcan::fuzz::Input in(data, size);
  ilcan::fuzz::ScriptBus bus(2);
  const auto node = static_cast<std::uint8_t>(1 + in.u8() % 127);
  ilcan::drivers::canopen::SdoClient sdo(bus, in.u8() % 2, node);
  std::array<std::uint8_t, 64> buf{};
  std::array<std::uint8_t, 40> payload{};
  for (auto& b : payload) b = in.u8();
  std::int64_t now = 0;
  std::size_t limit = 0;  // the buffer of the current upload [bytes]
  while (!in.empty()) {
    const std::uint8_t op = in.u8();
    if (!sdo.busy()) {
      const auto index = in.u16();
      const auto sub = in.u8();
      const std::size_t n = 1 + in.u8() % (op & 1 ? payload.size() : buf.size());
      const bool started =
          op & 1 ? sdo.start_download(index, sub, {payload.data(), n}, now, 1'000'000)
                 : sdo.start_upload(index, sub, {buf.data(), n}, now, 1'000'000);
      if (!started) ilcan::fuzz::broken("sdo", "an idle client refused a start");
      limit = n;
    }
    ilcan::drivers::RxFrame rx;
    rx.frame = in.frame();
    // Mostly replies from the server (0x580 + node), sometimes anything.
    if ((op & 0x30) != 0x30 && !rx.frame.extended()) rx.frame.id = 0x580U + node;
    rx.iface = static_cast<std::uint8_t>(in.u8() % 3);
    now += in.u8() * 10'000;
    rx.t_ns = now;
    (void)sdo.on_frame(rx);
    const SdoStatus before = sdo.poll(now);
    if (sdo.direction() == ilcan::drivers::canopen::SdoDirection::kUpload && sdo.data().size() > limit)
      ilcan::fuzz::broken("sdo", "more upload data than the buffer holds");
    if (sdo.direction() == ilcan::drivers::canopen::SdoDirection::kDownload && !sdo.data().empty())
      ilcan::fuzz::broken("sdo", "upload data reported for a download");
    if (before != SdoStatus::kInProgress && sdo.poll(now + 10'000'000) != before)
      ilcan::fuzz::broken("sdo", "a finished transfer changed its status");
  }
  return 0;
}
