// What a run measured: frame counts, throughput, per-frame latency from arrival to
// output, and the time each stage took, as percentiles.
#pragma once

#include <cstdint>
#include <limits>
#include <string>
#include <vector>

namespace persona {

struct Percentiles {
  double p50 = 0, p95 = 0, p99 = 0, max = 0;
};

/// Nearest-rank percentiles of `values` (all zero when empty).
Percentiles percentiles(std::vector<double> values);

struct StageStats {
  std::string name;
  Percentiles ms;
};

struct RunStats {
  std::int64_t frames_in = 0;       // produced by the source
  std::int64_t frames_out = 0;      // written by the sink
  std::int64_t frames_dropped = 0;  // live sources: stale frames replaced by newer ones
  double seconds = 0;               // wall time of the run
  double fps = 0;                   // frames_out / seconds
  Percentiles latency_ms;           // arrival -> written
  std::vector<StageStats> stages;   // in graph order: source, stages, sink
  // geometry: the median over the frames with a face of the transfer's roughness (its
  // displacement's Laplacian energy over the driver's); NaN: no such frame or no transfer
  double roughness = std::numeric_limits<double>::quiet_NaN();
  // geometry: the least-squares slope of the deformed puppet's inner-lip opening on the
  // driver's (inter-ocular distances of each), as eval's expression.mouth_gain on the videos;
  // NaN: fewer than two frames with a face, or a still driver
  double mouth_gain = std::numeric_limits<double>::quiet_NaN();

  /// {frames_in, frames_out, frames_dropped, fps, latency_ms{p50,p95,p99,max},
  ///  stages{NAME:{p50,p99}}, geometry{roughness, mouth_gain}}
  std::string to_json() const;
  /// The end-of-run summary for a terminal, several lines.
  std::string summary() const;
};

}  // namespace persona
