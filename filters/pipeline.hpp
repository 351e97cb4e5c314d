// The streaming pipeline: a oneTBB flow graph with the stages as nodes over one
// per-frame record, between a source and a sink (DESIGN §5).
//
//   feeder --> stage --> [sequencer] --> stage ... --> sequencer --> sink
//     ^                                                                 |
//     +------------------- in-flight limit (tokens) --------------------+
//
// The feeder takes a token per frame and the sink returns it, so at most max_in_flight
// frames are inside the graph and latency is bounded. Stateless stages may work on
// several frames at once; a sequencer restores source order before every serial stage but
// the first and before the sink (frames also overtake each other between serial nodes).
// Two source policies:
//  - file: the source is pulled only when a token is free (back-pressure): nothing is
//    dropped, frames out == frames in;
//  - live: the source is pulled on its own thread as fast as it delivers and only the
//    newest frame is kept; when the graph is full the stale frame is dropped and counted.
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "filters/run_stats.hpp"
#include "filters/stage.hpp"

namespace persona {

enum class SourcePolicy { file, live };

struct PipelineSettings {
  SourcePolicy policy = SourcePolicy::file;
  int max_in_flight = 4;
  std::string source_name = "decode";  // stage names in the statistics
  std::string sink_name = "encode";
};

/// Fills image, pts and arrival of the next frame; false at the end. Exceptions end the
/// run after the frames before them are written.
using FrameSource = std::function<bool(FrameRecord&)>;
/// Writes one frame; called serially, in source order.
using FrameSink = std::function<void(const FrameRecord&)>;
/// Progress of a run, called from the sink after each frame.
using ProgressFn = std::function<void(const RunStats&)>;

class Pipeline {
 public:
  Pipeline(std::vector<std::unique_ptr<Stage>> stages, PipelineSettings settings);

  /// Configures every stage in order for `input`; returns what the last stage emits.
  FrameFormat configure(const FrameFormat& input);

  /// Runs until the source ends or `stop` returns true, then drains the graph: every
  /// frame that entered it reaches the sink. Rethrows the first error of the source, a
  /// stage or the sink once the graph is drained; stats() then holds the run so far.
  /// `progress` may be empty (it sees frame counts and fps, not percentiles).
  const RunStats& run(const FrameSource& source, const FrameSink& sink,
                      const std::function<bool()>& stop, const ProgressFn& progress = {});

  const RunStats& stats() const { return stats_; }

 private:
  std::vector<std::unique_ptr<Stage>> stages_;
  PipelineSettings settings_;
  bool configured_ = false;
  RunStats stats_;
};

}  // namespace persona
