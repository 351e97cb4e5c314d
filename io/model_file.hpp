// The persona model file (DESIGN §3.7). Layout, all integers little-endian:
//   magic "\x89PERSONA"                  8 bytes
//   format version                       u32 (PersonaModel::kFormatVersion)
//   header length H                      u32
//   header: JSON, H bytes                self-describing summary (grid, counts, params)
//   payload raw size, compressed size    u64, u64
//   payload: zlib stream                 the arrays, in a fixed order per version
//   CRC-32 of every byte before it       u32
// A file is written to a temporary name and renamed; loading checks every size against
// the file and the checksum before it trusts a byte.
#pragma once

#include <filesystem>

#include <nlohmann/json.hpp>

#include "model/persona_model.hpp"

namespace persona::io {

/// Writes atomically (temporary name, then rename). Throws naming the file on failure.
void write_model(const PersonaModel& model, const std::filesystem::path& path);

/// Reads a model. Throws std::runtime_error "FILE: ..." saying whether the file is not a
/// persona model, is truncated, is corrupt (checksum) or is of a newer format version.
PersonaModel read_model(const std::filesystem::path& path);

/// The JSON header of a model (what `persona inspect --json` prints).
nlohmann::json model_header(const PersonaModel& model);

}  // namespace persona::io
