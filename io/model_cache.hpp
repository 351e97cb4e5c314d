// Derived models cached under the user's cache folder (DESIGN §7): a driver model built from
// the driver video itself when none is given (a file's sampled frames, or a camera's first
// seconds: filters/calibrate.hpp), keyed by a hash of the video's content (a camera: its name)
// and of the build parameters, and never trusted without its checksum (read_model checks it).
#pragma once

#include <atomic>
#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "config/config.hpp"
#include "io/collection.hpp"
#include "model/persona_model.hpp"

namespace persona::io {

/// $XDG_CACHE_HOME/persona, else ~/.cache/persona (created when missing).
std::filesystem::path cache_dir();

/// A hex key for a file's content and a parameter text (CRC-32 of each, and the size).
std::string content_key(const std::filesystem::path& file, const std::string& params);

using StatusFn = std::function<void(const std::string&)>;

/// Where the driver model of `input` is cached: keyed by the file's content for a file, by
/// its name for a camera (the same person is usually in front of it), with the build
/// parameters either way.
std::filesystem::path driver_cache_path(const std::string& input, const Config& cfg);

/// The model cached at `path`, if there is a sound one (a damaged one is reported to `status`
/// and ignored).
std::optional<PersonaModel> read_cached_model(const std::filesystem::path& path,
                                              const StatusFn& status);

/// A driver model from frames of the driver (as `persona build` builds one), photos in
/// parallel. `what` names the frames in the error thrown when none shows a usable face;
/// `cancel` (optional) stops the build with an exception.
PersonaModel build_driver_model(const std::vector<CollectionPhoto>& photos, const Config& cfg,
                                const std::string& what, const std::atomic<bool>* cancel = nullptr);

/// The model of the person in `video`, built from its frames (as `persona build VIDEO`
/// would) or read from the cache. `status` hears one line when a build starts; `cancel`
/// (optional) stops the build with an exception, nothing cached.
PersonaModel driver_model_from_video(const std::filesystem::path& video, const Config& cfg,
                                     const StatusFn& status,
                                     const std::atomic<bool>* cancel = nullptr);

}  // namespace persona::io
