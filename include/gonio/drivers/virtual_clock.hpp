// A Clock for the simulation: time moves only when someone sleeps on it (or calls advance()),
// and it moves instantly, so a simulated session runs faster than real time while still
// accounting the time a real rig would take. Thread-safe: under umockdev the device models run
// on umockdev's own thread while the host side sleeps on the same clock.
//
//   auto clock = std::make_shared<gonio::VirtualClock>();
//   clock->sleep_for(std::chrono::milliseconds(50));  // returns at once; now() is 50 ms later
#pragma once

#include <atomic>
#include <cstdint>

#include "gonio/drivers/devices.hpp"

namespace gonio {

class VirtualClock final : public Clock {
 public:
  explicit VirtualClock(Duration start = Duration::zero()) : ns_(start.count()) {}
  Duration now() const override { return Duration(ns_.load(std::memory_order_acquire)); }
  void sleep_for(Duration d) override {
    if (d.count() > 0) ns_.fetch_add(d.count(), std::memory_order_acq_rel);
  }
  void advance(Duration d) { sleep_for(d); }

 private:
  std::atomic<std::int64_t> ns_;
};

}  // namespace gonio
