// The simulation's clock (virtual_clock.hpp): a nanosecond counter that sleeping moves on.
#include "gonio/sim/virtual_clock.hpp"

namespace gonio::sim {

VirtualClock::VirtualClock(Duration start) : ns_(start.count()) {}

drivers::Clock::Duration VirtualClock::now() const {
  return Duration(ns_.load(std::memory_order_acquire));
}

void VirtualClock::sleep_for(Duration d) {
  if (d.count() > 0) ns_.fetch_add(d.count(), std::memory_order_acq_rel);
}

}  // namespace gonio::sim
