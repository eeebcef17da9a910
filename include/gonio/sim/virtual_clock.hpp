// A Clock for the simulation: time moves only when someone sleeps on it (or calls advance()),
// and it moves instantly, so a simulated session runs faster than real time while still
// accounting the time a real rig would take. Thread-safe: under umockdev the device models run
// on umockdev's own thread while the host side sleeps on the same clock.
//
//   auto clock = std::make_shared<gonio::sim::VirtualClock>();
//   clock->sleep_for(std::chrono::milliseconds(50));  // returns at once; now() is 50 ms later
#pragma once

#include <atomic>
#include <cstdint>

#include "gonio/drivers/devices.hpp"

namespace gonio::sim {

class VirtualClock final : public drivers::Clock {
 public:
  explicit VirtualClock(Duration start = Duration::zero());
  Duration now() const override;
  // Moves the time on by `d` (nothing for a zero or negative `d`) and returns at once.
  void sleep_for(Duration d) override;
  void advance(Duration d) { sleep_for(d); }

 private:
  std::atomic<std::int64_t> ns_;
};

}  // namespace gonio::sim
