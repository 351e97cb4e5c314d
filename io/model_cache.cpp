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

std::filesystem::path driver_cache_path(const std::string& input, const Config& cfg) {
  // The key leaves out the tables only the online stages and the tools read: changing how a
  // run tracks, transfers, draws or encodes leaves the driver's model as it was. Every other
  // table counts (a table added later counts until it is listed here).
  const std::string params = cfg.to_toml({"run", "encode", "v4l2", "bench", "eval", "track", "pose",
                                          "driver_flow", "transfer", "lighting", "relight",
                                          "render"});
  if (std::filesystem::is_regular_file(input))
    return cache_dir() / ("driver-" + content_key(input, params) + ".persona");
  const uLong name = crc32(0, reinterpret_cast<const Bytef*>(input.data()), input.size());
  const uLong pcrc = crc32(0, reinterpret_cast<const Bytef*>(params.data()), params.size());
  char key[64];
  std::snprintf(key, sizeof key, "camera-%08lx%08lx", name, pcrc);
  return cache_dir() / ("driver-" + std::string(key) + ".persona");
}

std::optional<PersonaModel> read_cached_model(const std::filesystem::path& path,
                                              const StatusFn& status) {
  if (!std::filesystem::exists(path)) return std::nullopt;
  try {
    return read_model(path);
  } catch (const std::exception& e) {
    if (status) status(std::string("ignoring a damaged cache entry: ") + e.what());
    return std::nullopt;
  }
}

PersonaModel build_driver_model(const std::vector<CollectionPhoto>& photos, const Config& cfg,
                                const std::string& what, const std::atomic<bool>* cancel) {
  ModelBuilder builder(cfg);
  tbb::parallel_for(0, static_cast<int>(photos.size()), [&](int i) {
    if (!(cancel && *cancel)) builder.add_photo(i, photos[i].name, photos[i].bgr);
  });
  if (cancel && *cancel) throw std::runtime_error("the driver model's build was cancelled");
  if (builder.accepted() == 0)
    throw std::runtime_error(what + ": no usable face to build the driver's model from");
  return builder.finish({}, cancel);
}

PersonaModel driver_model_from_video(const std::filesystem::path& video, const Config& cfg,
                                     const StatusFn& status, const std::atomic<bool>* cancel) {
  const auto path = driver_cache_path(video.string(), cfg);
  if (auto cached = read_cached_model(path, status)) return std::move(*cached);
  if (status)
    status("building the driver's model from " + video.string() + " (cached in " + path.string() +
           ")");
  PhotoCollection collection({video}, CollectionParams::from_config(cfg));
  std::vector<CollectionPhoto> photos;
  while (auto p = collection.next()) {
    if (cancel && *cancel) throw std::runtime_error("the driver model's build was cancelled");
    photos.push_back(std::move(*p));
  }
  PersonaModel m = build_driver_model(photos, cfg, video.string(), cancel);
  write_model(m, path);
  return m;
}

}  // namespace persona::io
