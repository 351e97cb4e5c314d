// The body of `persona run`: the io source and sink of a run's options tied to the flow
// graph of filters/ (DESIGN §5). Shared by the run command and by `persona eval`, which makes
// the output it measures when it is not given one.
#pragma once

#include <string>

#include "cli/command.hpp"

namespace persona::cli {

/// What `persona run` was asked to do (its command-line options).
struct RunOptions {
  std::string input, output, mode, format, stats, video_size, pixel_format;
  std::string puppet, driver_model;
  double framerate = 0;
  bool preview = false;  // show the output in a window
  ConfigOptions config;
};

/// Streams o.input through the graph of o.mode to o.output; writes o.stats when given and
/// the end-of-run summary on stderr. Closing the preview window stops it as Ctrl-C does. Throws on
/// a bad input, model or output, and rethrows a failure of the run after the output is finalised.
void run_pipeline(const RunOptions& o);

}  // namespace persona::cli
