// USBTMC query round trips per second through the in-process simulation: Pm100Radiometer ->
// SCPI -> USBTMC framing -> SimulatedBus -> simulated PM100 (SCPI interpreter, optical bench,
// detector noise) and back, one MEAS:POW? per reading. Baseline from the same run: the codec
// alone (encode the command and the read request, encode and decode the reply, parse the
// number), i.e. the framing cost without the bus, the meter or the bench.
#include <chrono>
#include <cstdio>
#include <memory>

#include "gonio/core/phong.hpp"
#include "gonio/drivers/pm100.hpp"
#include "gonio/drivers/scpi.hpp"
#include "gonio/drivers/usbtmc.hpp"
#include "gonio/drivers/usbtmc_device.hpp"
#include "gonio/sim/optical_bench.hpp"
#include "gonio/sim/pm100_device.hpp"
#include "gonio/sim/sim_bus.hpp"
#include "gonio/sim/virtual_clock.hpp"

using namespace gonio::drivers;

namespace {

using Clock = std::chrono::steady_clock;
constexpr double kTarget = 100000.0;

template <class F>
double rate(F&& once, double min_seconds) {
  for (int i = 0; i < 1000; ++i) once();  // warm up
  std::size_t n = 0;
  const auto start = Clock::now();
  double elapsed = 0;
  do {
    for (int i = 0; i < 1000; ++i) once();
    n += 1000;
    elapsed = std::chrono::duration<double>(Clock::now() - start).count();
  } while (elapsed < min_seconds);
  return static_cast<double>(n) / elapsed;
}

}  // namespace

int main() {
  using namespace gonio;
  using namespace gonio::sim;
  auto clock = std::make_shared<VirtualClock>();
  PhongModel model(PhongVariant::Normalized, 1, true);
  model.kd = {0.5};
  model.ks = {0.2};
  model.ka = {0.0};
  model.ns = {30};
  auto sample = std::make_shared<PhongBrdf>(model, std::vector<Channel>{{"R", 630.0}});
  DirectionPair geometry{deg_to_rad(30), 0, deg_to_rad(40), kPi};
  auto bench = std::make_shared<OpticalBench>(OpticalBenchConfig{}, sample,
                                              [&geometry] { return geometry; });
  Pm100SimConfig config;
  config.read_noise_rel = 1e-4;
  config.shot_noise_w = 1e-15;
  auto meter_model = std::make_shared<SimulatedPm100>(config, bench, clock);
  SimulatedBus bus(clock);
  bus.add(meter_model);
  auto meter = Pm100Radiometer::open(bus, config.identity.serial, {}, clock);

  double sink = 0;
  std::size_t step = 0;
  const double stack = rate(
      [&] {
        geometry.phi_o = kPi + 1e-6 * static_cast<double>(++step % 64);
        sink += meter->read_power(0);
      },
      1.0);

  // Codec alone: what the framing of one query costs.
  usbtmc::TagCounter tags;
  std::vector<std::uint8_t> out, reply;
  const std::string command = "MEAS:POW?\n";
  const std::string answer = "1.234567890E-07\n";
  const double codec = rate(
      [&] {
        out.clear();
        usbtmc::encode_dev_dep_msg_out(
            tags.next(),
            std::span(reinterpret_cast<const std::uint8_t*>(command.data()), command.size()), true,
            out);
        const std::uint8_t tag = tags.next();
        const auto request = usbtmc::encode_request_dev_dep_msg_in(tag, 4096);
        sink += request[4];
        reply.clear();
        usbtmc::encode_dev_dep_msg_in(
            tag, std::span(reinterpret_cast<const std::uint8_t*>(answer.data()), answer.size()),
            true, reply);
        const auto data = usbtmc::decode_reply(reply, tag, 4096, "bench");
        sink += scpi::parse_number(
            std::string_view(reinterpret_cast<const char*>(data.data()), data.size()), "bench");
      },
      0.5);

  std::printf(
      "USBTMC query round trips (MEAS:POW?: radiometer -> SCPI -> USBTMC -> SimulatedBus "
      "-> simulated PM100 -> optical bench):\n");
  std::printf("  stack:          %12.0f round trips/s  (%.2f x the 100000/s target)\n", stack,
              stack / kTarget);
  std::printf("  codec baseline: %12.0f round trips/s  (framing + number parsing only)\n", codec);
  std::printf("  stack / codec:  %12.3f\n", stack / codec);
  std::printf("  %s  (checksum %g)\n", stack >= kTarget ? "target met" : "BELOW TARGET", sink);
  return 0;
}
