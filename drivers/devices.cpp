// Shared pieces of the device interfaces: the steady system clock and the identity text used in
// every device error message.
#include "gonio/drivers/devices.hpp"

#include <cstdio>
#include <thread>

#include "gonio/drivers/usb.hpp"

namespace gonio {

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

std::string UsbIdentity::describe() const {
  char ids[16];
  std::snprintf(ids, sizeof ids, "%04x:%04x", vid, pid);
  std::string text = ids;
  if (!serial.empty()) text += " " + serial;
  return text;
}

}  // namespace gonio
