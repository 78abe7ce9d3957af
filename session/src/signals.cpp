// SIGINT and SIGTERM: the handler records the signal and sets the run's interrupt flag;
// nothing else (async-signal-safe: lock-free atomics only).
#include <csignal>

#include "ups/session.hpp"

namespace ups::session {

namespace {
std::atomic<int> g_signal{0};
std::atomic<std::atomic<bool>*> g_interrupt{nullptr};
static_assert(std::atomic<int>::is_always_lock_free && std::atomic<std::atomic<bool>*>::is_always_lock_free);

extern "C" void on_signal(int sig) {
  g_signal.store(sig);
  if (std::atomic<bool>* f = g_interrupt.load()) f->store(true);
}

struct sigaction g_old_int, g_old_term, g_old_pipe;
}  // namespace

SignalGuard::SignalGuard() {
  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  sa.sa_flags = 0;   // no SA_RESTART: a blocking read (the REPL's prompt) returns EINTR
  sigaction(SIGINT, &sa, &g_old_int);
  sigaction(SIGTERM, &sa, &g_old_term);
  struct sigaction ign {};
  ign.sa_handler = SIG_IGN;
  sigemptyset(&ign.sa_mask);
  sigaction(SIGPIPE, &ign, &g_old_pipe);
}

SignalGuard::~SignalGuard() {
  sigaction(SIGINT, &g_old_int, nullptr);
  sigaction(SIGTERM, &g_old_term, nullptr);
  sigaction(SIGPIPE, &g_old_pipe, nullptr);
  g_interrupt.store(nullptr);
}

const std::atomic<int>& SignalGuard::signal() { return g_signal; }
void SignalGuard::clear() { g_signal.store(0); }
void SignalGuard::set_interrupt(std::atomic<bool>* flag) {
  g_interrupt.store(flag);
  if (flag && g_signal.load() != 0) flag->store(true);   // a signal that came before the run
}

}  // namespace ups::session
