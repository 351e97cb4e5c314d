// A private scratch folder for a command's intermediate files (a made output, benchmark
// outputs, model builds), removed with everything in it when the command ends.
#pragma once

#include <filesystem>
#include <string>
#include <system_error>

#include <unistd.h>

namespace persona::cli {

class TempDir {
 public:
  /// $TMPDIR/persona-NAME-PID, emptied first (a crashed run may have left one behind).
  explicit TempDir(const std::string& name)
      : path_(std::filesystem::temp_directory_path() /
              ("persona-" + name + "-" + std::to_string(::getpid()))) {
    std::filesystem::remove_all(path_);
    std::filesystem::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;  // never throw from a destructor; a leftover folder is harmless
    std::filesystem::remove_all(path_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;

  const std::filesystem::path& path() const { return path_; }
  std::filesystem::path operator/(const std::string& name) const { return path_ / name; }

 private:
  std::filesystem::path path_;
};

}  // namespace persona::cli
