// The device-level interfaces the acquisition layer drives: one motion axis and one radiometer,
// plus the clock that paces them. Real hardware (APT over FTDI, USBTMC/SCPI) and the simulated
// devices both sit behind these, so everything above runs unchanged against either.
#pragma once

#include <chrono>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "gonio/core/error.hpp"

namespace gonio::drivers {

// A device failure; the message names the device (kind and serial). `kind` lets callers decide
// whether to retry (Timeout), reopen (Disconnected), change the meter range (OverRange) or stop
// (everything else).
class DeviceError : public Error {
 public:
  enum class Kind {
    Timeout,
    Disconnected,
    Busy,
    AccessDenied,
    NotFound,
    Protocol,
    Limit,
    Stalled,
    OverRange,  // a radiometer reading beyond its range (saturated)
    Other
  };
  DeviceError(Kind kind, const std::string& message) : Error(message), kind_(kind) {}
  Kind kind() const { return kind_; }

 private:
  Kind kind_;
};

// The kind in a word or two, as the session's event log records it ("timeout", "disconnect").
inline const char* kind_name(DeviceError::Kind kind) {
  switch (kind) {
    case DeviceError::Kind::Timeout:
      return "timeout";
    case DeviceError::Kind::Disconnected:
      return "disconnect";
    case DeviceError::Kind::Busy:
      return "busy";
    case DeviceError::Kind::AccessDenied:
      return "access denied";
    case DeviceError::Kind::NotFound:
      return "not found";
    case DeviceError::Kind::Protocol:
      return "protocol";
    case DeviceError::Kind::Limit:
      return "limit";
    case DeviceError::Kind::Stalled:
      return "stall";
    case DeviceError::Kind::OverRange:
      return "saturation";
    case DeviceError::Kind::Other:
      return "device error";
  }
  return "device error";
}

// Time source for waits. Real devices use the steady clock; the simulation uses a virtual clock
// that advances instantly on sleep, so a simulated session runs faster than real time while still
// accounting the time a real rig would take.
class Clock {
 public:
  using Duration = std::chrono::nanoseconds;
  virtual ~Clock() = default;
  virtual Duration now() const = 0;
  virtual void sleep_for(Duration d) = 0;
};

// The steady clock of this machine.
std::shared_ptr<Clock> system_clock();

struct StageStatus {
  double position_deg = 0;  // from the position counter
  double encoder_deg = 0;   // from the encoder (equal to position on open-loop stages)
  std::uint32_t bits = 0;   // raw APT status bits
  bool moving = false;
  bool homed = false;
  bool cw_limit = false;
  bool ccw_limit = false;
  bool error = false;
};

struct StageInfo {
  std::string serial;
  std::string model;
  std::string firmware;
  std::string notes;
  int channels = 1;
};

class MotionStage {
 public:
  virtual ~MotionStage() = default;
  virtual StageInfo info() = 0;
  virtual void identify() = 0;
  virtual void enable(bool on) = 0;
  // Homes and waits for MOVE_HOMED (or throws DeviceError Timeout / Stalled / Limit).
  virtual void home(std::chrono::milliseconds timeout) = 0;
  // Moves and waits for MOVE_COMPLETED; returns the status read at completion.
  virtual StageStatus move_absolute(double deg, std::chrono::milliseconds timeout) = 0;
  // The two halves of move_absolute, so that several stages move at the same time: start the
  // move on each, then wait for each. wait_move() throws DeviceError Other when no move was
  // started; a failed wait leaves no move started.
  virtual void start_move_absolute(double deg) = 0;
  virtual StageStatus wait_move(std::chrono::milliseconds timeout) = 0;
  virtual StageStatus move_relative(double deg, std::chrono::milliseconds timeout) = 0;
  virtual StageStatus status() = 0;
  virtual void stop(bool immediate) = 0;
  // Velocity in deg/s and acceleration in deg/s^2.
  virtual void set_velocity(double max_velocity, double acceleration) = 0;
  virtual double counts_per_degree() const = 0;
  // Reopens the device (by serial) after a disconnect.
  virtual void reopen() = 0;
  virtual std::string serial() const = 0;
};

struct RadiometerInfo {
  std::string manufacturer, model, serial, firmware;
  std::string sensor;  // SYST:SENS:IDN? answer, when the meter has one
  int channels = 1;
};

class Radiometer {
 public:
  virtual ~Radiometer() = default;
  virtual RadiometerInfo info() = 0;
  virtual int channel_count() const = 0;
  virtual void set_wavelength(int channel, double nm) = 0;
  virtual void set_averaging(int channel, int count) = 0;
  // Fixed range in watts (the meter picks the smallest range that holds it) or auto range.
  virtual void set_range(int channel, double watts) = 0;
  virtual void set_auto_range(int channel, bool on) = 0;
  virtual double range(int channel) = 0;
  // Dark zero with the source blocked; waits for completion.
  virtual void zero(int channel) = 0;
  // One power reading in watts. Throws DeviceError Kind::OverRange ("saturated") when the
  // reading is over range.
  virtual double read_power(int channel) = 0;
  virtual void reopen() = 0;
  virtual std::string serial() const = 0;
};

}  // namespace gonio::drivers
