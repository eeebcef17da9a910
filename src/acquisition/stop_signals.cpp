// SIGINT / SIGTERM: count stop requests for the session; a third request ends the process.
#include "gonio/acquisition/stop_signals.hpp"

#include <signal.h>

namespace gonio::acquisition {

namespace {

std::atomic<int> g_requests{0};
static_assert(std::atomic<int>::is_always_lock_free, "the handler needs a lock-free counter");

extern "C" void on_stop_signal(int) {
  const int level = g_requests.fetch_add(1) + 1;
  if (level >= 3) {
    // A third request: give up at once (the journal is consistent after every record).
    ::signal(SIGINT, SIG_DFL);
    ::signal(SIGTERM, SIG_DFL);
    ::raise(SIGTERM);
  }
}

void install(struct sigaction* old_int, struct sigaction* old_term) {
  g_requests = 0;
  struct sigaction sa {};
  sa.sa_handler = on_stop_signal;
  sigemptyset(&sa.sa_mask);
  sa.sa_flags = SA_RESTART;
  ::sigaction(SIGINT, &sa, old_int);
  ::sigaction(SIGTERM, &sa, old_term);
}

}  // namespace

StopSignals::StopSignals() {
  install(&old_int_, &old_term_);
}

void StopSignals::install_for_process() {
  install(nullptr, nullptr);
}

StopSignals::~StopSignals() {
  ::sigaction(SIGINT, &old_int_, nullptr);
  ::sigaction(SIGTERM, &old_term_, nullptr);
}

const std::atomic<int>& StopSignals::requests() {
  return g_requests;
}

}  // namespace gonio::acquisition
