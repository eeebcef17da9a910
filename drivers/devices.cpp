// The steady system clock of the device interfaces (devices.hpp).
#include "gonio/drivers/devices.hpp"

#include <thread>

namespace gonio::drivers {

namespace {

class SteadyClock final : public Clock {
 public:
  Duration now() const override {
    return std::chrono::duration_cast<Duration>(
        std::chrono::steady_clock::now().time_since_epoch());
  }
  void sleep_for(Duration d) override {
    if (d > Duration::zero()) std::this_thread::sleep_for(d);
  }
};

}  // namespace

std::shared_ptr<Clock> system_clock() {
  static const std::shared_ptr<Clock> clock = std::make_shared<SteadyClock>();
  return clock;
}

}  // namespace gonio::drivers
