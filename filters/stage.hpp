// What every per-frame stage of the flow graph is: configured once for the frames it will
// see, then called for each frame.
#pragma once

#include <string>

#include "filters/frame_record.hpp"

namespace persona {

/// The frames flowing between two stages.
struct FrameFormat {
  int width = 0, height = 0;
  double fps = 0;  // nominal; 0 when unknown
};

class Stage {
 public:
  virtual ~Stage() = default;
  /// Short name for statistics ("track", "render").
  virtual std::string name() const = 0;
  /// Stateful stages (tracking, temporal filters) see one frame at a time, in order;
  /// stateless ones may work on several frames at once.
  virtual bool serial() const = 0;
  /// Called before the first frame of a stream with what the stage will receive; returns
  /// what it emits (a side-by-side render doubles the width). It starts a new stream: what a
  /// stateful stage kept of earlier frames (smoothing, warm starts, a held frame) is dropped.
  virtual FrameFormat configure(const FrameFormat& input) = 0;
  virtual void process(FrameRecord& frame) = 0;
};

}  // namespace persona
