// Test helpers that run the persona executable (or any shell command) and capture what it
// says, and the temporary folders they work in.
#pragma once

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <system_error>
#include <vector>

#include <sys/wait.h>
#include <unistd.h>

namespace persona::test {

/// A wait status as a shell reports it: the exit code, or 128 + the signal that ended it.
inline int exit_code_of(int status) {
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

struct CommandResult {
  int exit_code = -1;
  std::string output;  ///< what the command wrote to stdout
};

/// Runs `command` by sh and captures its stdout (stderr is the test's unless redirected).
inline CommandResult capture(const std::string& command) {
  CommandResult r;
  FILE* p = ::popen(command.c_str(), "r");
  if (!p) return r;
  char buf[4096];
  for (std::size_t n; (n = std::fread(buf, 1, sizeof buf, p)) > 0;) r.output.append(buf, n);
  r.exit_code = exit_code_of(::pclose(p));
  return r;
}

/// Runs `command` by sh; `output` holds its stdout and stderr together.
inline CommandResult run_command(const std::string& command) {
  return capture(command + " 2>&1");
}

/// Standard output of `command`.
inline std::string output_of(const std::string& command) {
  return capture(command).output;
}

/// Exit code of `command` run by sh (its output goes to the test's).
inline int sh(const std::string& command) {
  return exit_code_of(std::system(command.c_str()));
}

/// The non-empty lines of `text`.
inline std::vector<std::string> lines_of(const std::string& text) {
  std::vector<std::string> v;
  std::size_t a = 0;
  for (std::size_t b; (b = text.find('\n', a)) != std::string::npos; a = b + 1)
    if (b > a) v.push_back(text.substr(a, b - a));
  return v;
}

/// The shell command that runs the persona executable with `args`.
inline std::string persona_cmd(const std::string& args) {
  return std::string("'") + PERSONA_EXE + "' " + args;
}

/// Shell lines that wait (at most ~2 min) until a `persona run` writing the file `out` has
/// started (its temporary file holds the header): a signal sent before persona installs its
/// handler would be lost, and loading the executable can take seconds (emulated guests).
inline std::string wait_for_output(const std::string& out) {
  const std::filesystem::path p(out);
  // Appended piecewise: "." + std::string trips a false -Wrestrict in g++ 12 at -O3.
  std::string name(1, '.');
  name += p.filename().string();
  name += ".tmp-";
  const std::string temp = (p.parent_path() / name).string();
  return "for i in $(seq 600); do for f in '" + temp +
         "'*; do [ -s \"$f\" ] && break 2; done; sleep 0.2; done; ";
}

/// Waits (at most ~2 min, a watchdog) until process `pid` has a handler for `signal`
/// (/proc/PID/status, SigCgt): a signal sent before it is installed takes its default
/// action instead, and how long a process takes to get there depends on the machine's load.
/// false if it never did, or the process is gone.
inline bool wait_until_catches(pid_t pid, int signal) {
  const std::string status = "/proc/" + std::to_string(pid) + "/status";
  for (int i = 0; i < 1200; ++i) {
    FILE* f = std::fopen(status.c_str(), "r");
    if (!f) return false;
    char line[256];
    unsigned long long caught = 0;
    while (std::fgets(line, sizeof line, f))
      if (std::sscanf(line, "SigCgt: %llx", &caught) == 1) break;
    std::fclose(f);
    if (caught >> (signal - 1) & 1) return true;
    ::usleep(100000);
  }
  return false;
}

/// A new empty folder of the system's temp directory, named for `name` (unique per call).
inline std::filesystem::path fresh_dir(const std::string& name) {
  std::string path =
      (std::filesystem::temp_directory_path() / ("persona_" + name + "_XXXXXX")).string();
  if (!::mkdtemp(path.data()))
    throw std::filesystem::filesystem_error("mkdtemp", path,
                                            std::error_code(errno, std::generic_category()));
  return path;
}

/// A fresh_dir removed with its contents at the end of the test.
struct TempDir {
  std::filesystem::path path;
  explicit TempDir(const std::string& name = "test") : path(fresh_dir(name)) {}
  ~TempDir() { std::filesystem::remove_all(path); }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  std::string operator/(const std::string& name) const { return (path / name).string(); }
};

}  // namespace persona::test
