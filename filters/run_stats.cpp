#include "filters/run_stats.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include <nlohmann/json.hpp>

namespace persona {

Percentiles percentiles(std::vector<double> v) {
  Percentiles p;
  if (v.empty()) return p;
  std::sort(v.begin(), v.end());
  const auto rank = [&](double q) {
    const auto i = static_cast<std::size_t>(std::ceil(q * static_cast<double>(v.size())));
    return v[std::clamp<std::size_t>(i, 1, v.size()) - 1];
  };
  p.p50 = rank(0.50);
  p.p95 = rank(0.95);
  p.p99 = rank(0.99);
  p.max = v.back();
  return p;
}

std::string RunStats::to_json() const {
  nlohmann::ordered_json j;
  j["frames_in"] = frames_in;
  j["frames_out"] = frames_out;
  j["frames_dropped"] = frames_dropped;
  j["fps"] = fps;
  j["seconds"] = seconds;
  j["latency_ms"] = {{"p50", latency_ms.p50},
                     {"p95", latency_ms.p95},
                     {"p99", latency_ms.p99},
                     {"max", latency_ms.max}};
  nlohmann::ordered_json s = nlohmann::ordered_json::object();
  for (const StageStats& st : stages) s[st.name] = {{"p50", st.ms.p50}, {"p99", st.ms.p99}};
  j["stages"] = s;
  const auto number = [](double v) {
    return std::isnan(v) ? nlohmann::ordered_json() : nlohmann::ordered_json(v);
  };
  j["geometry"] = {{"roughness", number(roughness)}, {"mouth_gain", number(mouth_gain)}};
  return j.dump(2) + "\n";
}

std::string RunStats::summary() const {
  char line[256];
  std::string out;
  std::snprintf(line, sizeof line, "frames in %lld, out %lld, dropped %lld; %.1f fps over %.2f s\n",
                static_cast<long long>(frames_in), static_cast<long long>(frames_out),
                static_cast<long long>(frames_dropped), fps, seconds);
  out += line;
  std::snprintf(line, sizeof line, "latency ms: p50 %.1f  p95 %.1f  p99 %.1f  max %.1f\n",
                latency_ms.p50, latency_ms.p95, latency_ms.p99, latency_ms.max);
  out += line;
  if (!std::isnan(roughness)) {
    std::snprintf(line, sizeof line, "geometry: roughness %.2f (puppet / driver)", roughness);
    out += line;
    if (!std::isnan(mouth_gain)) {
      std::snprintf(line, sizeof line, ", mouth gain %.2f", mouth_gain);
      out += line;
    }
    out += "\n";
  }
  for (const StageStats& st : stages) {
    std::snprintf(line, sizeof line, "  %-12s p50 %7.2f ms  p99 %7.2f ms\n", st.name.c_str(),
                  st.ms.p50, st.ms.p99);
    out += line;
  }
  return out;
}

}  // namespace persona
