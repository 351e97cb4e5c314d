// `--require KEY>=VALUE` / `KEY<=VALUE`: figures of a report turned into pass/fail for
// scripts. KEY is a dotted path into the report JSON (e.g. identity.puppet_share).
#pragma once

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace persona::eval {

struct Requirement {
  std::string key;
  bool at_least = true;  ///< >= (else <=)
  double value = 0;
  std::string text;  ///< as written
};

/// Parses one requirement. Throws std::runtime_error naming it when it is not
/// KEY>=NUMBER or KEY<=NUMBER ("inf" is a number here).
Requirement parse_requirement(const std::string& text);

/// The figure a dotted key names in a report: a number, +/-infinity for "inf"/"-inf", NaN
/// when the figure is null (not measured). Throws std::runtime_error for a key the report
/// does not have, or one that names a table rather than a figure.
double report_value(const nlohmann::json& report, const std::string& key);

/// One line per failed requirement, "KEY>=VALUE failed: measured M" (or "not measured");
/// empty when all pass.
std::vector<std::string> failed_requirements(const nlohmann::json& report,
                                             const std::vector<Requirement>& reqs);

/// A figure as it is printed and stored: "inf" for infinities, else %.4g.
std::string format_figure(double v);

}  // namespace persona::eval
