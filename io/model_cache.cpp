#include "io/model_cache.hpp"

#include <cstdlib>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include <tbb/parallel_for.h>
#include <zlib.h>

#include "build/build_model.hpp"
#include "io/collection.hpp"
#include "io/model_file.hpp"

namespace persona::io {

std::filesystem::path cache_dir() {
  std::filesystem::path base;
  if (const char* x = std::getenv("XDG_CACHE_HOME"); x && *x)
    base = x;
  else if (const char* h = std::getenv("HOME"); h && *h)
    base = std::filesystem::path(h) / ".cache";
  else
    base = std::filesystem::temp_directory_path();
  const auto dir = base / "persona";
  std::filesystem::create_directories(dir);
  return dir;
}

std::string content_key(const std::filesystem::path& file, const std::string& params) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw std::runtime_error(file.string() + ": cannot read");
  uLong crc = crc32(0, nullptr, 0);
  std::uint64_t size = 0;
  std::vector<char> buf(1 << 20);
  while (in) {
    in.read(buf.data(), static_cast<std::streamsize>(buf.size()));
    const auto n = static_cast<uInt>(in.gcount());
    crc = crc32(crc, reinterpret_cast<const Bytef*>(buf.data()), n);
    size += n;
  }
  const uLong pcrc = crc32(0, reinterpret_cast<const Bytef*>(params.data()), params.size());
  char key[64];
  std::snprintf(key, sizeof key, "%08lx%08lx-%llx", crc, pcrc,
                static_cast<unsigned long long>(size));
  return key;
}

PersonaModel driver_model_from_video(const std::filesystem::path& video, const Config& cfg,
                                     const std::function<void(const std::string&)>& status) {
  const auto path = cache_dir() / ("driver-" + content_key(video, cfg.to_toml()) + ".persona");
  if (std::filesystem::exists(path)) {
    try {
      return read_model(path);
    } catch (const std::exception& e) {
      if (status) status(std::string("ignoring a damaged cache entry: ") + e.what());
    }
  }
  if (status)
    status("building the driver's model from " + video.string() + " (cached in " + path.string() +
           ")");
  ModelBuilder builder(cfg);
  PhotoCollection collection({video}, CollectionParams::from_config(cfg));
  std::vector<CollectionPhoto> photos;
  while (auto p = collection.next()) photos.push_back(std::move(*p));
  tbb::parallel_for(0, static_cast<int>(photos.size()),
                    [&](int i) { builder.add_photo(i, photos[i].name, photos[i].bgr); });
  if (builder.accepted() == 0)
    throw std::runtime_error(video.string() + ": no usable face to build the driver's model from");
  PersonaModel m = builder.finish({});
  write_model(m, path);
  return m;
}

}  // namespace persona::io
