// The session's fault policy (private to the acquisition layer): every device operation of a
// session runs through it. Timeouts and malformed replies are retried with doubling back-off,
// disconnects reopen the device by serial and retry, an over-range reading goes back to the
// caller (the measurement loop changes range), everything else ends the session (SessionStop).
// Each fault is counted and written to the event log.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <type_traits>
#include <utility>

#include "gonio/acquisition/session.hpp"
#include "gonio/drivers/devices.hpp"
#include "session_folder.hpp"

namespace gonio::acquisition {

// Ends a session: the message names the axis or device; the session then stops all axes.
struct SessionStop {
  std::string message;
};

struct FaultCounters {
  std::size_t faults = 0, retries = 0, reopens = 0, range_changes = 0;
};

class FaultPolicy {
 public:
  // Takes opts.max_retries, opts.first_backoff and opts.max_reopens; waits on `clock`.
  FaultPolicy(const SessionOptions& opts, drivers::Clock& clock, EventLog& log,
              FaultCounters& counters)
      : opts_(opts), clock_(clock), log_(log), counters_(counters) {}

  // The plan index the operations belong to (kCalibrationSample during the set-up), for the log.
  std::uint64_t sample = kCalibrationSample;

  // Runs `operation` until it succeeds, handling its DeviceErrors as above; `reopen` reopens the
  // device (and puts its settings back). `what` names the operation for the log and the stop
  // message: a string, or a function that makes one (called only when something went wrong, so
  // the common path formats nothing). A DeviceError of kind OverRange is rethrown untouched.
  template <class What, class Operation, class Reopen>
  auto run(const std::string& device, const What& what, Operation&& operation, Reopen&& reopen)
      -> decltype(operation()) {
    int timeouts = 0;
    for (;;) {
      try {
        return operation();
      } catch (const drivers::DeviceError& e) {
        if (e.kind() == drivers::DeviceError::Kind::OverRange) throw;
        std::string name;
        if constexpr (std::is_invocable_v<const What&>)
          name = what();
        else
          name = what;
        handle(device, name, e, timeouts, [&] { reopen(); });
      }
    }
  }

 private:
  // Logs the fault, then waits out the back-off (timeouts, malformed replies) or reopens the
  // device (disconnects) and returns so that the operation is tried again, or throws SessionStop.
  // `timeouts` counts the operation's retries so far.
  void handle(const std::string& device, const std::string& what, const drivers::DeviceError& e,
              int& timeouts, const std::function<void()>& reopen);
  void reopen_with_backoff(const std::string& device, const std::function<void()>& reopen);
  nlohmann::json sample_json() const;

  const SessionOptions& opts_;
  drivers::Clock& clock_;
  EventLog& log_;
  FaultCounters& counters_;
};

// A Radiometer whose every call goes through the fault policy; the calibration procedure and the
// measurement loop both use it.
class GuardedMeter final : public drivers::Radiometer {
 public:
  GuardedMeter(drivers::Radiometer& meter, FaultPolicy& policy, std::string label)
      : meter_(meter), policy_(policy), label_(std::move(label)) {}
  drivers::RadiometerInfo info() override {
    return run("info", [&] { return meter_.info(); });
  }
  int channel_count() const override { return meter_.channel_count(); }
  void set_wavelength(int c, double nm) override {
    run("set wavelength", [&] { meter_.set_wavelength(c, nm); });
  }
  void set_averaging(int c, int n) override {
    run("set averaging", [&] { meter_.set_averaging(c, n); });
  }
  void set_range(int c, double w) override {
    run("set range", [&] { meter_.set_range(c, w); });
  }
  void set_auto_range(int c, bool on) override {
    run("set auto range", [&] { meter_.set_auto_range(c, on); });
  }
  double range(int c) override {
    return run("read range", [&] { return meter_.range(c); });
  }
  void zero(int c) override {
    run("dark zero", [&] { meter_.zero(c); });
  }
  double read_power(int c) override {
    return run("reading", [&] {
      if (before_reading) before_reading();
      return meter_.read_power(c);
    });
  }
  void reopen() override { meter_.reopen(); }
  std::string serial() const override { return meter_.serial(); }

  std::function<void()> before_reading;
  // Puts the settings back after a reopen (a meter that lost power starts from its defaults).
  std::function<void(drivers::Radiometer&)> after_reopen;

 private:
  template <class F>
  auto run(const char* what, F&& f) -> decltype(f()) {
    return policy_.run(label_, what, f, [&] {
      meter_.reopen();
      if (after_reopen) after_reopen(meter_);
    });
  }
  drivers::Radiometer& meter_;
  FaultPolicy& policy_;
  std::string label_;
};

}  // namespace gonio::acquisition
