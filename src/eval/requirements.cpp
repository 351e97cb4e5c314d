#include "eval/requirements.hpp"

#include <cmath>
#include <cstdio>
#include <limits>
#include <stdexcept>

namespace persona::eval {
namespace {

double parse_number(const std::string& s, const std::string& text) {
  if (s == "inf" || s == "+inf") return std::numeric_limits<double>::infinity();
  if (s == "-inf") return -std::numeric_limits<double>::infinity();
  size_t used = 0;
  double v = 0;
  try {
    v = std::stod(s, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used == 0 || used != s.size() || !std::isfinite(v))
    throw std::runtime_error("--require " + text + ": '" + s + "' is not a number");
  return v;
}

}  // namespace

Requirement parse_requirement(const std::string& text) {
  Requirement r;
  r.text = text;
  size_t op = text.find(">=");
  if (op == std::string::npos) {
    op = text.find("<=");
    r.at_least = false;
  }
  if (op == std::string::npos || op == 0)
    throw std::runtime_error("--require " + text + ": expected KEY>=VALUE or KEY<=VALUE");
  r.key = text.substr(0, op);
  r.value = parse_number(text.substr(op + 2), text);
  return r;
}

double report_value(const nlohmann::json& report, const std::string& key) {
  const nlohmann::json* node = &report;
  size_t start = 0;
  while (true) {
    const size_t dot = key.find('.', start);
    const std::string part = key.substr(start, dot - start);
    if (!node->is_object() || !node->contains(part))
      throw std::runtime_error("--require: the report has no figure '" + key + "'");
    node = &(*node)[part];
    if (dot == std::string::npos) break;
    start = dot + 1;
  }
  if (node->is_null()) return std::numeric_limits<double>::quiet_NaN();
  if (node->is_string() && node->get<std::string>() == "inf")
    return std::numeric_limits<double>::infinity();
  if (node->is_boolean()) return node->get<bool>() ? 1 : 0;
  if (!node->is_number()) throw std::runtime_error("--require: '" + key + "' is not a figure");
  return node->get<double>();
}

std::vector<std::string> failed_requirements(const nlohmann::json& report,
                                             const std::vector<Requirement>& reqs) {
  std::vector<std::string> failed;
  for (const auto& r : reqs) {
    const double v = report_value(report, r.key);
    if (std::isnan(v)) {
      failed.push_back(r.text + " failed: not measured");
      continue;
    }
    if (r.at_least ? v >= r.value : v <= r.value) continue;
    failed.push_back(r.text + " failed: measured " + format_figure(v));
  }
  return failed;
}

std::string format_figure(double v) {
  if (std::isnan(v)) return "n/a";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.4g", v);
  return buf;
}

}  // namespace persona::eval
