// Output files that appear under their final name only when complete: written to a
// temporary name in the same folder, renamed on commit, removed otherwise.
#pragma once

#include <filesystem>

namespace persona::io {

class AtomicFile {
 public:
  /// Reserves `.NAME.tmp-PID` beside `path`. Throws std::runtime_error naming the path if
  /// it cannot be created there (an unwritable output fails before any work) or if `path`
  /// exists and is not a regular file (a device, a named pipe).
  explicit AtomicFile(const std::filesystem::path& path);
  ~AtomicFile();
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;

  const std::filesystem::path& temp_path() const { return temp_; }
  const std::filesystem::path& path() const { return path_; }
  /// Flushes the temporary file to disk and renames it to the final name.
  void commit();

 private:
  std::filesystem::path path_, temp_;
  bool committed_ = false;
};

/// Removes every uncommitted temporary file; async-signal-safe (for a second Ctrl-C).
void remove_pending_temp_files() noexcept;

}  // namespace persona::io
