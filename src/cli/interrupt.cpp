#include "cli/interrupt.hpp"

#include <csignal>

#include <unistd.h>

#include "io/atomic_file.hpp"

namespace persona::cli {
namespace {

std::atomic<bool> g_stop{false};

void on_signal(int sig) {
  if (g_stop.exchange(true)) {
    persona::io::remove_pending_temp_files();
    ::_exit(128 + sig);
  }
}

}  // namespace

const std::atomic<bool>& install_interrupt_handler() {
  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  // A reader that closed our stdout (`persona run -o - | head`) makes writes fail with EPIPE,
  // which ends the run with an error like any failed write, instead of killing it unfinished.
  std::signal(SIGPIPE, SIG_IGN);
  return g_stop;
}

}  // namespace persona::cli
