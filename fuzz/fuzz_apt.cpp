// libFuzzer target for everything that reads bytes from an APT controller: FTDI status-byte
// stripping, the APT frame splitter, frame and payload decoders, and the simulated controller's
// own parser of host bytes. Any input must end in a result or a gonio::Error, never a crash,
// an over-read or a hang.
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "gonio/drivers/apt.hpp"
#include "gonio/drivers/ftdi.hpp"
#include "gonio/sim/apt_controller.hpp"
#include "gonio/sim/virtual_clock.hpp"

using namespace gonio::drivers;

namespace {

void decode_payloads(const gonio::drivers::apt::Frame& f) {
  using namespace gonio::drivers::apt;
  const auto p = f.payload();
  try {
    switch (f.id) {
      case kHwGetInfo:
        (void)decode_hw_info(p).firmware();
        break;
      case kHwRichResponse:
        (void)decode_rich_response(p);
        break;
      case kMotGetVelParams:
      case kMotSetVelParams:
        (void)decode_vel_params(p);
        break;
      case kMotGetHomeParams:
      case kMotSetHomeParams:
        (void)decode_home_params(p);
        break;
      case kMotGetPosCounter:
      case kMotSetPosCounter:
      case kMotMoveAbsolute:
      case kMotMoveRelative:
        (void)decode_channel_value(p);
        break;
      default:
        if (carries_status(f.id)) (void)decode_status(f.id, p);
    }
  } catch (const gonio::Error&) {
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace gonio;
  using namespace gonio::sim;
  if (size == 0) return 0;
  const std::span<const std::uint8_t> input(data, size);

  // 1. The device stream as the FTDI chip delivers it: packets of 8..512 bytes with status.
  const std::size_t packet = 8 + (data[0] % 64) * 8;
  std::vector<std::uint8_t> payload;
  try {
    ftdi::strip_status(input.subspan(1), packet, payload);
  } catch (const Error&) {
    payload.assign(input.begin() + 1, input.end());
  }

  // 2. Split into frames, fed in uneven chunks; decode whatever comes out.
  apt::FrameSplitter splitter;
  apt::Frame frame;
  std::string error;
  std::size_t at = 0, chunk = 1 + data[0] % 17;
  while (at < payload.size()) {
    const std::size_t n = std::min(chunk, payload.size() - at);
    splitter.feed(std::span<const std::uint8_t>(payload.data() + at, n));
    at += n;
    chunk = chunk * 3 % 29 + 1;
    for (;;) {
      const auto r = splitter.next(frame, error);
      if (r == apt::FrameSplitter::Result::NeedMore) break;
      if (r == apt::FrameSplitter::Result::Frame) decode_payloads(frame);
    }
  }
  try {
    decode_payloads(apt::decode_frame(input));
  } catch (const Error&) {
  }

  // 3. The simulated controller parsing the same bytes as host traffic.
  auto clock = std::make_shared<VirtualClock>();
  SimAptController sim(SimAptConfig{}, clock);
  std::vector<std::uint8_t> none;
  sim.control(0x40, ftdi::kSetBaudRate, 0x001A, 0, none);
  sim.control(0x40, ftdi::kSetData, ftdi::kData8N1, 1, none);
  sim.control(0x40, ftdi::kSetFlowCtrl, 0, ftdi::kFlowRtsCts | 1, none);
  sim.control(0x40, ftdi::kModemCtrl, ftdi::kRtsHigh, 1, none);
  try {
    sim.bulk_out(0x02, payload);
    clock->advance(std::chrono::seconds(data[0]));
    (void)sim.bulk_in(0x81, 512);
  } catch (const Error&) {
  }
  return 0;
}
