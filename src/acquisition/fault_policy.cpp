// The session's fault policy: what each kind of DeviceError leads to (see fault_policy.hpp).
#include "fault_policy.hpp"

#include <algorithm>

namespace gonio::acquisition {

using json = nlohmann::json;

json FaultPolicy::sample_json() const {
  return sample == kCalibrationSample ? json("calibration") : json(sample);
}

void FaultPolicy::handle(const std::string& device, const std::string& what,
                         const drivers::DeviceError& e, int& timeouts,
                         const std::function<void()>& reopen) {
  ++counters_.faults;
  const json where = {{"device", device},
                      {"operation", what},
                      {"kind", kind_name(e.kind())},
                      {"sample", sample_json()}};
  // A timeout or a malformed reply (corrupted or truncated frame; the drivers resynchronise their
  // framing before reporting it) is retried: every operation the session repeats is idempotent
  // (absolute moves, settings, readings).
  if (e.kind() == drivers::DeviceError::Kind::Timeout ||
      e.kind() == drivers::DeviceError::Kind::Protocol) {
    if (++timeouts > opts_.max_retries) {
      log_.write("fault", e.what(), where);
      throw SessionStop{device + ": " + what +
                        (e.kind() == drivers::DeviceError::Kind::Timeout
                             ? " timed out "
                             : " got a malformed reply ") +
                        std::to_string(timeouts) + " times in a row (" + e.what() + ")"};
    }
    const auto backoff = opts_.first_backoff * (1 << (timeouts - 1));
    log_.write("fault",
               std::string(e.what()) + "; retry " + std::to_string(timeouts) + " after " +
                   std::to_string(backoff.count()) + " ms",
               where);
    ++counters_.retries;
    clock_.sleep_for(backoff);
    return;
  }
  if (e.kind() == drivers::DeviceError::Kind::Disconnected) {
    log_.write("fault", std::string(e.what()) + "; reopening by serial", where);
    reopen_with_backoff(device, reopen);
    return;
  }
  log_.write("fault", e.what(), where);
  if (e.kind() == drivers::DeviceError::Kind::Limit ||
      e.kind() == drivers::DeviceError::Kind::Stalled)
    throw SessionStop{
        device + ": " +
        (e.kind() == drivers::DeviceError::Kind::Limit ? "limit switch hit" : "stalled") +
        " during " + what + " (" + e.what() + ")"};
  throw SessionStop{device + ": " + what + " failed (" + e.what() + ")"};
}

// Waits first_backoff, doubled after each failed attempt (up to 1024 times), before each attempt.
void FaultPolicy::reopen_with_backoff(const std::string& device,
                                      const std::function<void()>& reopen) {
  for (int attempt = 1;; ++attempt) {
    const auto backoff = opts_.first_backoff * (1 << std::min(attempt - 1, 10));
    clock_.sleep_for(backoff);
    try {
      reopen();
      ++counters_.reopens;
      log_.write("reopen", device + " reopened after " + std::to_string(attempt) + " attempt(s)",
                 {{"device", device}});
      return;
    } catch (const drivers::DeviceError& e) {
      ++counters_.faults;
      log_.write("fault", std::string("reopen failed: ") + e.what(),
                 {{"device", device}, {"kind", kind_name(e.kind())}});
      if (attempt >= opts_.max_reopens)
        throw SessionStop{device + ": could not be reopened after a disconnect (" + e.what() + ")"};
    }
  }
}

}  // namespace gonio::acquisition
