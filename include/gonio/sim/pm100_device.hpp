// A simulated PM100-class power meter as a USB device (a UsbDeviceModel): the device side of
// USBTMC (bulk headers validated, replies framed and split across transfers, class requests
// including GET_CAPABILITIES, abort and clear) over the meter's SCPI interpreter
// (pm100_scpi.hpp) and physics (pm100_physics.hpp: readings from a virtual optical bench), for 1
// or 3 channels. Faults (faults.hpp) are injected by configuration. Thread-safe: under umockdev
// the handlers run on another thread.
#pragma once

#include <chrono>
#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "gonio/drivers/devices.hpp"
#include "gonio/drivers/usb.hpp"
#include "gonio/sim/faults.hpp"
#include "gonio/sim/optical_bench.hpp"
#include "gonio/sim/pm100_physics.hpp"
#include "gonio/sim/pm100_scpi.hpp"

namespace gonio::sim {

struct Pm100SimStats {
  std::uint64_t transfers = 0;
  std::uint64_t requests_in = 0;  // REQUEST_DEV_DEP_MSG_IN received
  std::uint64_t messages = 0;     // complete command messages executed
  std::uint64_t aborts_in = 0, aborts_out = 0, clears = 0, capabilities = 0;
  std::uint64_t malformed = 0;  // bulk OUT transfers rejected
};

class SimulatedPm100 final : public drivers::UsbDeviceModel {
 public:
  SimulatedPm100(Pm100SimConfig config, std::shared_ptr<OpticalBench> bench,
                 std::shared_ptr<drivers::Clock> clock);

  drivers::UsbIdentity identity() const override;
  drivers::UsbEndpoints endpoints() const override;
  std::optional<std::size_t> control(std::uint8_t request_type, std::uint8_t request,
                                     std::uint16_t value, std::uint16_t index,
                                     std::span<std::uint8_t> data) override;
  void bulk_out(std::uint8_t endpoint, std::span<const std::uint8_t> data) override;
  std::optional<std::vector<std::uint8_t>> bulk_in(std::uint8_t endpoint,
                                                   std::size_t max_length) override;

  // Plugs the meter back in after a disconnect (it powers up fresh: settings reset).
  void reconnect();
  bool disconnected() const;
  void set_faults(Pm100SimFaults faults);
  Pm100SimStats stats() const;

  // The settings as the meter holds them (0-based channel).
  double wavelength(int channel) const;
  int averaging(int channel) const;
  bool auto_range(int channel) const;
  double range(int channel) const;
  double zero_offset(int channel) const;

  // The reading the meter would give now without noise (for tests), in watts.
  double expected_reading(int channel) const;

  OpticalBench& bench() { return *bench_; }

 private:
  struct PendingRequest {
    std::uint8_t tag = 0;
    std::uint32_t max_size = 0;
    std::optional<ReplyFault> fault;
  };

  void count_transfer();
  void reset_state();
  void reset_transfers();

  Pm100SimConfig config_;
  std::shared_ptr<OpticalBench> bench_;
  std::string name_;
  mutable std::mutex mutex_;
  Pm100Physics physics_;  // refers to config_
  Pm100Scpi scpi_;        // refers to config_ and physics_

  std::string input_;
  bool input_overflow_ = false;
  std::optional<PendingRequest> pending_;
  std::vector<std::uint8_t> in_transfer_;
  std::size_t in_offset_ = 0;
  std::uint8_t last_out_tag_ = 0;
  std::uint8_t last_in_tag_ = 0;
  bool disconnected_ = false;
  Pm100SimStats stats_;
};

}  // namespace gonio::sim
