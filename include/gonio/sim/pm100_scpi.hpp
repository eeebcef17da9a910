// The SCPI command interpreter of a simulated PM100-class meter: the commands of the real meters
// (*IDN?, SYST:ERR?, MEAS:POW?, SENS:CORR:WAV, ranges, averaging, dark zero, INIT / FETC? / READ?,
// ...) with long / short mnemonics and numeric channel suffixes, over the meter's physics
// (pm100_physics.hpp), and the error queue. Answers queue in output() for the device side
// (pm100_device.hpp) to frame. Not thread-safe: the device calls it under its lock.
#pragma once

#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "gonio/sim/pm100_physics.hpp"

namespace gonio::sim {

class Pm100Scpi {
 public:
  // Keeps references to `config` and `physics` (both owned by the device).
  Pm100Scpi(const Pm100SimConfig& config, Pm100Physics& physics);

  // The power-up state: no errors, no output, no fetched readings (the physics is not touched).
  void reset();
  // Executes one complete message (commands separated by ';' or newlines); a message while an
  // answer is unread discards the answer (-410). Answers are appended to output(), the message's
  // last answer ending with a newline.
  void execute_message(std::string_view message);
  // A bus TRIGGER: a reading on every channel, kept for FETCh?.
  void trigger();
  // The message in progress exceeded the input buffer (-363).
  void input_overrun();
  // Whether *RST asked for the device's transfer state to be reset too (since the last call).
  bool take_reset_request();

  // Answer text not yet sent to the host.
  std::string& output() { return output_; }
  bool has_errors() const { return !errors_.empty(); }

 private:
  void execute(std::string_view command);
  void push_error(int code, std::string_view text);
  void answer(std::string text);
  void answer_number(double value);

  const Pm100SimConfig& config_;
  Pm100Physics& physics_;
  std::vector<std::pair<int, std::string>> errors_;
  std::string output_;
  std::vector<std::optional<double>> fetched_;  // per channel, for FETCh?
  bool reset_requested_ = false;
};

}  // namespace gonio::sim
