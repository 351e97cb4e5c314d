// A command that did its work but ends with a status scripts act on (e.g. `eval --require`
// exit 3): main prints the message as it is, not as an error, and exits with the code.
#pragma once

#include <stdexcept>
#include <string>

namespace persona::cli {

struct ExitStatus : std::runtime_error {
  int code;
  ExitStatus(int exit_code, const std::string& message)
      : std::runtime_error(message), code(exit_code) {}
};

}  // namespace persona::cli
