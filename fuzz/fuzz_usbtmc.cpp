// libFuzzer target for everything that parses bytes from a USBTMC device: the reply-header
// decoder, multi-transfer assembly through UsbtmcDevice (packets split anywhere), SCPI number /
// *IDN? / SYST:ERR? parsing, and the simulated meter's own bulk OUT decoder and SCPI interpreter.
// Malformed input must end in gonio::Error (DeviceError), never a crash or an over-read.
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <memory>
#include <string_view>
#include <vector>

#include "gonio/core/brdf.hpp"
#include "gonio/drivers/scpi.hpp"
#include "gonio/drivers/usbtmc.hpp"
#include "gonio/drivers/usbtmc_device.hpp"
#include "gonio/sim/optical_bench.hpp"
#include "gonio/sim/pm100_device.hpp"
#include "gonio/sim/virtual_clock.hpp"

using namespace gonio::drivers;
using namespace gonio::sim;

namespace {

using Bytes = std::vector<std::uint8_t>;

// Replays fuzzer-chosen bulk IN chunks; anything written is dropped.
class FuzzTransport final : public gonio::drivers::UsbTransport {
 public:
  explicit FuzzTransport(std::deque<Bytes> chunks) : chunks_(std::move(chunks)) {
    id_.vid = 0x1313;
    id_.pid = 0x8072;
    id_.serial = "FUZZ";
  }
  const gonio::drivers::UsbIdentity& identity() const override { return id_; }
  gonio::drivers::UsbEndpoints endpoints() const override { return {0x02, 0x81, 0, 64}; }
  std::size_t control(std::uint8_t, std::uint8_t, std::uint16_t, std::uint16_t,
                      std::span<std::uint8_t> data, std::chrono::milliseconds) override {
    return next_into(data);
  }
  void bulk_write(std::uint8_t, std::span<const std::uint8_t>, std::chrono::milliseconds) override {
  }
  std::size_t bulk_read(std::uint8_t, std::span<std::uint8_t> buffer,
                        std::chrono::milliseconds) override {
    return next_into(buffer);
  }
  void clear_halt(std::uint8_t) override {}

 private:
  std::size_t next_into(std::span<std::uint8_t> buffer) {
    if (chunks_.empty())
      throw gonio::drivers::DeviceError(gonio::drivers::DeviceError::Kind::Timeout, "fuzz: empty");
    Bytes c = std::move(chunks_.front());
    chunks_.pop_front();
    const std::size_t n = std::min(c.size(), buffer.size());
    std::copy(c.begin(), c.begin() + static_cast<std::ptrdiff_t>(n), buffer.begin());
    return n;
  }
  gonio::drivers::UsbIdentity id_;
  std::deque<Bytes> chunks_;
};

// Splits the input into chunks, each preceded by a one-byte length.
std::deque<Bytes> chunks_of(const std::uint8_t* data, std::size_t size) {
  std::deque<Bytes> chunks;
  std::size_t i = 0;
  while (i < size && chunks.size() < 64) {
    const std::size_t n = std::min<std::size_t>(data[i], size - i - 1);
    chunks.emplace_back(data + i + 1, data + i + 1 + n);
    i += 1 + n;
  }
  return chunks;
}

class FlatBrdf final : public gonio::Brdf {
 public:
  const std::vector<gonio::Channel>& channels() const override { return channels_; }
  void eval(const gonio::Vec3&, const gonio::Vec3&, std::span<double> fr) const override {
    for (auto& v : fr) v = 0.3;
  }
  std::string name() const override { return "flat"; }

 private:
  std::vector<gonio::Channel> channels_{{"Y", 550.0}};
};

void fuzz_reply(const std::uint8_t* data, std::size_t size) {
  if (size < 5) return;
  const std::uint8_t tag = data[0];
  const std::uint32_t requested = static_cast<std::uint32_t>(data[1]) |
                                  static_cast<std::uint32_t>(data[2]) << 8 |
                                  static_cast<std::uint32_t>(data[3]) << 16;
  const std::span<const std::uint8_t> transfer(data + 4, size - 4);
  gonio::drivers::usbtmc::ReplyHeader h;
  const auto payload = gonio::drivers::usbtmc::decode_reply(transfer, tag, requested, "fuzz", &h);
  // The returned span must lie inside the input.
  if (payload.size() > transfer.size() || payload.data() < transfer.data() ||
      payload.data() + payload.size() > transfer.data() + transfer.size())
    __builtin_trap();
}

void fuzz_device_read(const std::uint8_t* data, std::size_t size) {
  if (size < 2) return;
  gonio::drivers::UsbtmcOptions options;
  options.read_chunk = 1 + data[0] % 64;
  options.max_reply = 1 + data[1] * 4u;
  options.max_status_polls = 4;
  options.status_poll_interval = std::chrono::milliseconds(0);
  gonio::drivers::UsbtmcDevice device(
      std::make_unique<FuzzTransport>(chunks_of(data + 2, size - 2)), options, "fuzz");
  const auto message = device.read();
  if (message.size() > options.max_reply) __builtin_trap();
}

void fuzz_scpi(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  if (const auto v = gonio::drivers::scpi::try_parse_number(text); v && !std::isfinite(*v))
    __builtin_trap();
  try {
    gonio::drivers::scpi::parse_idn(text, "fuzz");
  } catch (const gonio::Error&) {
  }
  try {
    gonio::drivers::scpi::parse_error(text, "fuzz");
  } catch (const gonio::Error&) {
  }
  gonio::drivers::scpi::parse_number(text, "fuzz");
}

void fuzz_simulated_meter(const std::uint8_t* data, std::size_t size) {
  static auto clock = std::make_shared<gonio::sim::VirtualClock>();
  auto bench = std::make_shared<gonio::sim::OpticalBench>(
      gonio::sim::OpticalBenchConfig{}, std::make_shared<FlatBrdf>(), [] {
        return gonio::DirectionPair{0.5, 0, 0.6, 3};
      });
  gonio::sim::Pm100SimConfig config;
  config.channels = 3;
  gonio::sim::SimulatedPm100 meter(config, bench, clock);
  for (auto& chunk : chunks_of(data, size)) {
    try {
      meter.bulk_out(0x02, chunk);
    } catch (const gonio::Error&) {
    }
    try {
      if (auto in = meter.bulk_in(0x81, 64); in && in->size() > 64) __builtin_trap();
    } catch (const gonio::Error&) {
    }
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  try {
    switch (data[0] % 4) {
      case 0:
        fuzz_reply(data + 1, size - 1);
        break;
      case 1:
        fuzz_device_read(data + 1, size - 1);
        break;
      case 2:
        fuzz_scpi(data + 1, size - 1);
        break;
      default:
        fuzz_simulated_meter(data + 1, size - 1);
        break;
    }
  } catch (const gonio::Error&) {
    // Rejected input: the expected outcome for most of it.
  }
  return 0;
}
