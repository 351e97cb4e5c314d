#include "config/config.hpp"

#include <cstdlib>
#include <fstream>
#include <functional>
#include <sstream>
#include <stdexcept>

namespace persona {
namespace {

std::string where(const toml::source_region& src, std::string_view fallback) {
  std::string file = src.path ? std::string(*src.path) : std::string(fallback);
  if (src.begin.line == 0) return file;
  return file + ":" + std::to_string(src.begin.line);
}

std::string type_name(toml::node_type t) {
  switch (t) {
    case toml::node_type::string:
      return "a string";
    case toml::node_type::integer:
      return "an integer";
    case toml::node_type::floating_point:
      return "a number";
    case toml::node_type::boolean:
      return "a boolean";
    case toml::node_type::array:
      return "an array";
    case toml::node_type::table:
      return "a table";
    default:
      return "a date or time";
  }
}

toml::table parse(std::string_view text, std::string_view origin) {
  try {
    return toml::parse(text, origin);
  } catch (const toml::parse_error& e) {
    throw std::runtime_error("config: " + where(e.source(), origin) + ": " +
                             std::string(e.description()));
  }
}

}  // namespace

Config Config::from_string(std::string_view text, std::string_view origin) {
  Config c;
  c.table_ = parse(text, origin);
  // Record every leaf's origin so range errors in the defaults are located too.
  std::function<void(const toml::table&, const std::string&)> walk =
      [&](const toml::table& t, const std::string& prefix) {
        for (auto&& [k, v] : t) {
          std::string key = prefix + std::string(k.str());
          if (const auto* sub = v.as_table())
            walk(*sub, key + ".");
          else
            c.origin_[key] = where(v.source(), origin);
        }
      };
  walk(c.table_, "");
  return c;
}

Config Config::load_default() {
  const auto path = data_dir() / "default.toml";
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(path.string() + ": cannot read the default configuration");
  std::stringstream ss;
  ss << in.rdbuf();
  return from_string(ss.str(), path.string());
}

void Config::merge_file(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(path.string() + ": cannot read config file");
  std::stringstream ss;
  ss << in.rdbuf();
  merge_string(ss.str(), path.string());
}

void Config::merge_string(std::string_view text, std::string_view origin) {
  merge_table(parse(text, origin), "", std::string(origin));
}

void Config::merge_table(const toml::table& overrides, const std::string& prefix,
                         const std::string& origin) {
  for (auto&& [k, v] : overrides) {
    const std::string key = prefix + std::string(k.str());
    const std::string at = where(v.source(), origin);
    const toml::node* base = table_.at_path(key).node();
    if (!base) throw std::runtime_error("config: " + at + ": unknown key '" + key + "'");
    if (const auto* sub = v.as_table()) {
      if (!base->is_table())
        throw std::runtime_error("config: " + at + ": '" + key + "' is a value, not a table");
      merge_table(*sub, key + ".", origin);
      continue;
    }
    const bool int_for_real = base->is_floating_point() && v.is_integer();
    if (base->type() != v.type() && !int_for_real)
      throw std::runtime_error("config: " + at + ": '" + key + "' must be " +
                               type_name(base->type()) + ", got " + type_name(v.type()));
    // Replace the leaf in its parent table.
    const auto dot = key.rfind('.');
    toml::table* parent =
        dot == std::string::npos ? &table_ : table_.at_path(key.substr(0, dot)).as_table();
    const std::string leaf = dot == std::string::npos ? key : key.substr(dot + 1);
    if (int_for_real)
      parent->insert_or_assign(leaf, static_cast<double>(v.as_integer()->get()));
    else
      parent->insert_or_assign(leaf, v);
    origin_[key] = at;
  }
}

void Config::set(std::string_view assignment) {
  const auto eq = assignment.find('=');
  const std::string origin = "--set " + std::string(assignment);
  if (eq == std::string_view::npos || eq == 0)
    throw std::runtime_error("config: " + origin + ": expected key=value");
  const std::string key(assignment.substr(0, eq));
  const std::string value(assignment.substr(eq + 1));
  const toml::node* base = table_.at_path(key).node();
  if (!base) throw std::runtime_error("config: " + origin + ": unknown key '" + key + "'");

  toml::table parsed;
  // A bare word for a string key needs no quotes on the command line.
  if (base->is_string() && (value.empty() || (value.front() != '"' && value.front() != '\'')))
    parsed.insert("v", value);
  else
    try {
      parsed = toml::parse("v = " + value, origin);
    } catch (const toml::parse_error& e) {
      throw std::runtime_error("config: " + origin + ": bad value for '" + key +
                               "': " + std::string(e.description()));
    }
  // Rebuild as a nested table {a = {b = value}} and merge it like a file.
  toml::table nested;
  toml::table* cur = &nested;
  std::string_view rest = key;
  for (auto dot = rest.find('.'); dot != std::string_view::npos; dot = rest.find('.')) {
    cur = cur->insert_or_assign(std::string(rest.substr(0, dot)), toml::table{})
              .first->second.as_table();
    rest.remove_prefix(dot + 1);
  }
  cur->insert_or_assign(std::string(rest), *parsed.get("v"));
  merge_table(nested, "", origin);
}

const toml::node& Config::node(std::string_view key) const {
  const toml::node* n = table_.at_path(key).node();
  // Code asking for a key that default.toml lacks is a programmer error, but say which.
  if (!n) throw std::logic_error("config key '" + std::string(key) + "' missing from default.toml");
  return *n;
}

void Config::fail(std::string_view key, const std::string& why) const {
  auto it = origin_.find(key);
  const std::string at = it == origin_.end() ? "" : it->second + ": ";
  throw std::runtime_error("config: " + at + "'" + std::string(key) + "' " + why);
}

double Config::real(std::string_view key, double lo, double hi) const {
  const auto& n = node(key);
  const auto v = n.value<double>();
  if (!v) fail(key, "must be a number");
  if (!(*v >= lo && *v <= hi))
    fail(key, "= " + std::to_string(*v) + " is out of range [" + std::to_string(lo) + ", " +
                  std::to_string(hi) + "]");
  return *v;
}

std::int64_t Config::integer(std::string_view key, std::int64_t lo, std::int64_t hi) const {
  const auto& n = node(key);
  if (!n.is_integer()) fail(key, "must be an integer");
  const auto v = n.as_integer()->get();
  if (v < lo || v > hi)
    fail(key, "= " + std::to_string(v) + " is out of range [" + std::to_string(lo) + ", " +
                  std::to_string(hi) + "]");
  return v;
}

bool Config::boolean(std::string_view key) const {
  const auto& n = node(key);
  if (!n.is_boolean()) fail(key, "must be a boolean");
  return n.as_boolean()->get();
}

std::string Config::string(std::string_view key) const {
  const auto& n = node(key);
  if (!n.is_string()) fail(key, "must be a string");
  return n.as_string()->get();
}

std::array<int, 3> Config::rgb(std::string_view key) const {
  const std::string v = string(key);
  std::array<int, 3> c{};
  const auto hex = [](char h) {
    return h >= '0' && h <= '9'   ? h - '0'
           : h >= 'a' && h <= 'f' ? h - 'a' + 10
           : h >= 'A' && h <= 'F' ? h - 'A' + 10
                                  : -1;
  };
  bool ok = v.size() == 7 && v[0] == '#';
  for (int k = 0; ok && k < 3; ++k) {
    const int hi = hex(v[1 + 2 * k]), lo = hex(v[2 + 2 * k]);
    ok = hi >= 0 && lo >= 0;
    c[k] = 16 * hi + lo;
  }
  if (!ok) fail(key, "= \"" + v + "\" is not a colour #rrggbb");
  return c;
}

std::string Config::choice(std::string_view key,
                           std::initializer_list<std::string_view> choices) const {
  std::string v = string(key);
  std::string list;
  for (auto c : choices) {
    if (c == v) return v;
    list += (list.empty() ? "" : ", ") + std::string(c);
  }
  fail(key, "= \"" + v + "\" is not one of: " + list);
}

std::string Config::to_toml(std::initializer_list<std::string_view> without) const {
  toml::table kept = table_;
  for (std::string_view t : without) kept.erase(t);
  // Every string as a basic "..." string with escapes: toml++ writes a string with a newline
  // as a multi-line literal even when it holds three single quotes, which then do not parse.
  std::ostringstream os;
  os << toml::toml_formatter(
      kept, toml::toml_formatter::default_flags & ~(toml::format_flags::allow_literal_strings |
                                                    toml::format_flags::allow_multi_line_strings));
  return os.str();
}

std::filesystem::path data_dir() {
  if (const char* env = std::getenv("PERSONA_DATA_DIR"); env && *env) return env;
  const std::filesystem::path source = PERSONA_SOURCE_DATA_DIR;
  if (std::filesystem::exists(source / "default.toml")) return source;
  return PERSONA_INSTALL_DATA_DIR;
}

}  // namespace persona
