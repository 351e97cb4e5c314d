// Derived models cached under the user's cache folder (DESIGN §7): a driver model built from
// the driver video itself when none is given, keyed by a hash of the video's content and of
// the build parameters, and never trusted without its checksum (read_model checks it).
#pragma once

#include <filesystem>
#include <functional>
#include <string>

#include "config/config.hpp"
#include "model/persona_model.hpp"

namespace persona::io {

/// $XDG_CACHE_HOME/persona, else ~/.cache/persona (created when missing).
std::filesystem::path cache_dir();

/// A hex key for a file's content and a parameter text (CRC-32 of each, and the size).
std::string content_key(const std::filesystem::path& file, const std::string& params);

/// The model of the person in `video`, built from its frames (as `persona build VIDEO`
/// would) or read from the cache. `status` hears one line when a build starts.
PersonaModel driver_model_from_video(const std::filesystem::path& video, const Config& cfg,
                                     const std::function<void(const std::string&)>& status);

}  // namespace persona::io
