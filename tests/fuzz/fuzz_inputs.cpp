#include "fuzz_inputs.hpp"

#include <cstring>
#include <stdexcept>
#include <string>
#include <string_view>

#include <sys/mman.h>
#include <unistd.h>
#include <zlib.h>

#include "config/config.hpp"
#include "io/media/media_input.hpp"
#include "io/model_file.hpp"

namespace persona::fuzz {
namespace {

// The input as a file without touching the disk: a memfd, opened by its /proc path the way
// a user's file is opened.
class MemFile {
 public:
  explicit MemFile(std::string_view bytes) : fd_(::memfd_create("persona-fuzz", MFD_CLOEXEC)) {
    if (fd_ < 0) throw std::logic_error("memfd_create failed");
    for (size_t done = 0; done < bytes.size();) {
      const ssize_t n = ::write(fd_, bytes.data() + done, bytes.size() - done);
      if (n <= 0) throw std::logic_error("memfd write failed");
      done += static_cast<size_t>(n);
    }
  }
  ~MemFile() { ::close(fd_); }
  MemFile(const MemFile&) = delete;
  MemFile& operator=(const MemFile&) = delete;
  std::string path() const { return "/proc/self/fd/" + std::to_string(fd_); }

 private:
  int fd_;
};

template <typename T>
void append(std::string& s, T v) {
  s.append(reinterpret_cast<const char*>(&v), sizeof v);
}

std::uint32_t crc_of(std::string_view s) {
  return static_cast<std::uint32_t>(
      crc32(0, reinterpret_cast<const Bytef*>(s.data()), static_cast<uInt>(s.size())));
}

// Mode 2 of model_file: magic (8), version (4), header length H (4), header (H), then the
// raw payload; returns the file io::write_model would frame around them.
std::string frame_payload(std::string_view in) {
  constexpr size_t kPrefix = 16;
  if (in.size() < kPrefix) return std::string(in);
  std::uint32_t header_size;
  std::memcpy(&header_size, in.data() + 12, 4);
  if (header_size > in.size() - kPrefix) return std::string(in);
  const std::string_view prefix = in.substr(0, kPrefix + header_size);
  const std::string_view raw = in.substr(prefix.size());
  uLongf packed_size = compressBound(static_cast<uLong>(raw.size()));
  std::string packed(packed_size, '\0');
  if (compress(reinterpret_cast<Bytef*>(packed.data()), &packed_size,
               reinterpret_cast<const Bytef*>(raw.data()), static_cast<uLong>(raw.size())) != Z_OK)
    throw std::logic_error("zlib compress failed");
  packed.resize(packed_size);
  std::string file(prefix);
  append<std::uint64_t>(file, raw.size());
  append<std::uint64_t>(file, packed.size());
  file += packed;
  append(file, crc_of(file));
  return file;
}

}  // namespace

int model_file(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  const std::string_view in(reinterpret_cast<const char*>(data) + 1, size - 1);
  std::string file;
  switch (data[0] % 3) {
    case 0:
      file = in;
      break;
    case 1:
      file = in;
      if (file.size() >= 4) {
        const std::uint32_t crc = crc_of(std::string_view(file).substr(0, file.size() - 4));
        std::memcpy(file.data() + file.size() - 4, &crc, 4);
      }
      break;
    default:
      file = frame_payload(in);
  }
  const MemFile f(file);
  try {
    io::read_model(f.path());
    return 1;
  } catch (const std::runtime_error&) {
    return 0;
  }
}

int config(const std::uint8_t* data, std::size_t size) {
  static const Config defaults = Config::load_default();
  if (size == 0) return 0;
  const std::string_view text(reinterpret_cast<const char*>(data) + 1, size - 1);
  Config c = defaults;
  try {
    if (data[0] % 2 == 0)
      c.merge_string(text, "fuzz.toml");
    else
      c.set(text);
  } catch (const std::runtime_error&) {
    return 0;
  }
  // What was accepted is stored in models and statistics and must read back.
  Config::from_string(c.to_toml(), "to_toml");
  return 1;
}

int media(const std::uint8_t* data, std::size_t size) {
  av_log_set_level(AV_LOG_QUIET);  // libav's complaints about the damage are expected
  const MemFile f(std::string_view(reinterpret_cast<const char*>(data), size));
  int frames = 0;
  try {
    io::MediaInput in(f.path(), 1);
    in.on_audio([](const AVPacket&) {});
    io::DecodedFrame frame;
    while (frames < 32 && in.read(frame)) ++frames;
  } catch (const std::runtime_error&) {
  }
  return frames;
}

}  // namespace persona::fuzz
