// APT status round trips per second through the in-process simulation, full stack: AptStage ->
// APT framing -> FTDI packets -> SimulatedBus -> simulated K10CR1. Baseline in the same run:
// the codec alone (encode the request and the reply, split and decode the reply). Target:
// at least 100,000 full-stack round trips per second.
#include <chrono>
#include <cstdio>
#include <memory>

#include "gonio/drivers/apt.hpp"
#include "gonio/drivers/apt_stage.hpp"
#include "gonio/sim/apt_controller.hpp"
#include "gonio/sim/sim_bus.hpp"
#include "gonio/sim/virtual_clock.hpp"

using namespace gonio::drivers;
using namespace gonio::sim;

namespace {

using Steady = std::chrono::steady_clock;
constexpr double kTarget = 100000;

double full_stack_rate(int iterations) {
  auto clock = std::make_shared<gonio::sim::VirtualClock>();
  gonio::sim::SimulatedBus bus(clock);
  bus.add(std::make_shared<gonio::sim::SimAptController>(gonio::sim::SimAptConfig{}, clock));
  gonio::drivers::AptStage stage(bus, gonio::drivers::AptStageConfig::for_serial("55000001"),
                                 clock);
  std::int64_t sink = 0;
  for (int i = 0; i < 1000; ++i) sink += stage.raw_status().position;  // warm-up
  const auto t0 = Steady::now();
  for (int i = 0; i < iterations; ++i) sink += stage.raw_status().bits;
  const double s = std::chrono::duration<double>(Steady::now() - t0).count();
  if (sink == 42) std::puts("");
  return iterations / s;
}

double codec_rate(int iterations) {
  using namespace gonio::drivers::apt;
  FrameSplitter splitter;
  Frame frame;
  std::string error;
  std::vector<std::uint8_t> wire;
  std::int64_t sink = 0;
  const auto t0 = Steady::now();
  for (int i = 0; i < iterations; ++i) {
    wire.clear();
    append_frame(header_frame(kMotReqStatusUpdate, 1, 0), wire);
    const Frame request = decode_frame(wire);
    wire.clear();
    const Status s{1, i, i, 0, 0x80002500u, true};
    append_frame(
        data_frame(kMotGetStatusUpdate, encode_status_update(s), request.source, request.dest),
        wire);
    splitter.feed(wire);
    if (splitter.next(frame, error) == FrameSplitter::Result::Frame)
      sink += decode_status(frame.id, frame.payload()).position;
  }
  const double sec = std::chrono::duration<double>(Steady::now() - t0).count();
  if (sink == 42) std::puts("");
  return iterations / sec;
}

}  // namespace

int main() {
  const int n = 300000;
  const double codec = codec_rate(n);
  const double full = full_stack_rate(n);
  std::printf("APT codec alone (baseline):        %12.0f round trips/s\n", codec);
  std::printf("APT status, full simulated stack:  %12.0f round trips/s\n", full);
  std::printf("full stack / target (100000/s):    %12.2f\n", full / kTarget);
  std::printf("full stack / codec baseline:       %12.3f\n", full / codec);
  return full >= kTarget ? 0 : 1;
}
