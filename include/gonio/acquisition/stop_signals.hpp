// SIGINT / SIGTERM handling for an acquisition: the first signal asks the session to finish the
// current sample and stop, the second to abandon it (it is not recorded), the third ends the
// process at once (the journal is consistent after every record). The session reads the request
// count through SessionOptions::stop.
#pragma once

#include <atomic>
#include <csignal>

namespace gonio::acquisition {

// Installs the handlers for its lifetime (one at a time per process) and restores the previous
// ones after; the request count starts at 0.
class StopSignals {
 public:
  StopSignals();
  ~StopSignals();
  StopSignals(const StopSignals&) = delete;
  StopSignals& operator=(const StopSignals&) = delete;

  // The number of stop requests received so far.
  static const std::atomic<int>& requests();

 private:
  struct sigaction old_int_ {};
  struct sigaction old_term_ {};
};

}  // namespace gonio::acquisition
