// Ctrl-C for long commands: the first SIGINT/SIGTERM asks the command to stop cleanly
// (it polls the flag), the second removes pending temporary outputs and exits at once.
#pragma once

#include <atomic>
#include <stdexcept>

namespace persona::cli {

/// Thrown by a command that stopped because it was asked to; persona exits with 130.
struct Interrupted : std::runtime_error {
  Interrupted() : std::runtime_error("interrupted; nothing written") {}
};

/// Installs the handlers (idempotent) and returns the flag the first signal sets. SIGPIPE
/// is ignored: a write to a closed pipe fails with EPIPE instead.
const std::atomic<bool>& install_interrupt_handler();

}  // namespace persona::cli
