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

  // Installs the handlers for the rest of the process, never restored (a command-line tool's
  // case: a signal that arrives while the process reports and exits then counts as a request
  // instead of killing it before it has said how to continue); the request count starts at 0.
  static void install_for_process();

  // The number of stop requests received so far.
  static const std::atomic<int>& requests();

 private:
  struct sigaction old_int_ {};
  struct sigaction old_term_ {};
};

}  // namespace gonio::acquisition
