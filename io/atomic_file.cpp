#include "io/atomic_file.hpp"

#include <array>
#include <atomic>
#include <cerrno>
#include <cstring>
#include <stdexcept>

#include <fcntl.h>
#include <unistd.h>

namespace persona::io {
namespace {

// Fixed slots of plain C strings, so a signal handler can unlink them safely.
constexpr int kSlots = 16;
constexpr int kPathMax = 4096;
std::array<std::array<char, kPathMax>, kSlots> g_paths{};
std::array<std::atomic<bool>, kSlots> g_used{};

int claim(const std::string& p) {
  if (p.size() >= kPathMax) return -1;
  for (int i = 0; i < kSlots; ++i) {
    bool expected = false;
    if (g_used[i].compare_exchange_strong(expected, true)) {
      std::memcpy(g_paths[i].data(), p.c_str(), p.size() + 1);
      return i;
    }
  }
  return -1;
}

void release(const std::string& p) {
  for (int i = 0; i < kSlots; ++i)
    if (g_used[i] && p == g_paths[i].data()) g_used[i] = false;
}

}  // namespace

AtomicFile::AtomicFile(const std::filesystem::path& path) : path_(path) {
  // A rename would replace a device or a named pipe with a regular file.
  std::error_code ec;
  const auto status = std::filesystem::status(path, ec);
  if (std::filesystem::exists(status) && !std::filesystem::is_regular_file(status))
    throw std::runtime_error(path.string() + ": not a regular file; cannot write here");
  const auto dir = path.has_parent_path() ? path.parent_path() : std::filesystem::path(".");
  // Appended piecewise: "." + std::string trips a false -Wrestrict in g++ 12 at -O3.
  std::string name(1, '.');
  name += path.filename().string();
  name += ".tmp-";
  name += std::to_string(::getpid());
  temp_ = dir / name;
  const int fd = ::open(temp_.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  if (fd < 0)
    throw std::runtime_error(path.string() + ": cannot write here (" + std::strerror(errno) + ")");
  ::close(fd);
  claim(temp_.string());
}

AtomicFile::~AtomicFile() {
  if (!committed_) {
    std::error_code ec;
    std::filesystem::remove(temp_, ec);
  }
  release(temp_.string());
}

void AtomicFile::commit() {
  const int fd = ::open(temp_.c_str(), O_WRONLY);
  if (fd >= 0) {
    ::fsync(fd);
    ::close(fd);
  }
  std::error_code ec;
  std::filesystem::rename(temp_, path_, ec);
  if (ec)
    throw std::runtime_error(path_.string() + ": cannot rename into place (" + ec.message() + ")");
  committed_ = true;
}

void remove_pending_temp_files() noexcept {
  for (int i = 0; i < kSlots; ++i)
    if (g_used[i].load()) ::unlink(g_paths[i].data());
}

}  // namespace persona::io
