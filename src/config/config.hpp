// The configuration: config/default.toml is the schema (every key, its type and its
// documentation); files given with --config and --set assignments may only override
// keys that exist there, with values of the same type.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <initializer_list>
#include <map>
#include <string>
#include <string_view>

#include <toml++/toml.h>

namespace persona {

class Config {
 public:
  /// The defaults from `data_dir()/default.toml`.
  static Config load_default();
  /// Parses `text` as the defaults (for tests); `origin` names it in messages.
  static Config from_string(std::string_view text, std::string_view origin);

  /// Overrides keys from a TOML file. Throws std::runtime_error naming the file, line
  /// and key for a parse error, an unknown key or a value of the wrong type.
  void merge_file(const std::filesystem::path& path);
  /// Overrides keys from TOML text (as merge_file, `origin` names it in messages).
  void merge_string(std::string_view text, std::string_view origin);
  /// Applies one `key=value` assignment (value in TOML syntax; a bare word is a string).
  void set(std::string_view assignment);

  /// Typed accessors with range checks; a bad value throws naming key and origin.
  double real(std::string_view key, double lo, double hi) const;
  std::int64_t integer(std::string_view key, std::int64_t lo, std::int64_t hi) const;
  bool boolean(std::string_view key) const;
  std::string string(std::string_view key) const;
  std::string choice(std::string_view key, std::initializer_list<std::string_view> choices) const;
  /// A colour written "#rrggbb": its red, green and blue, 0-255.
  std::array<int, 3> rgb(std::string_view key) const;

  /// The effective configuration as TOML (stored in models and stats), without the tables
  /// named in `without`.
  std::string to_toml(std::initializer_list<std::string_view> without = {}) const;

 private:
  const toml::node& node(std::string_view key) const;
  [[noreturn]] void fail(std::string_view key, const std::string& why) const;
  void merge_table(const toml::table& overrides, const std::string& prefix,
                   const std::string& origin);

  toml::table table_;
  std::map<std::string, std::string, std::less<>> origin_;  // key -> "file:line"
};

/// Folder holding default.toml and template/: $PERSONA_DATA_DIR, else the source tree's
/// config/ (a build-tree binary), else the install prefix's share/persona.
std::filesystem::path data_dir();

}  // namespace persona
