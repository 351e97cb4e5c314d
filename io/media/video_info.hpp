// What a video stream says about itself before it is decoded.
#pragma once

#include <cstdint>

#include "io/media/libav.hpp"

namespace persona::io {

struct VideoInfo {
  int width = 0, height = 0;  // upright, i.e. after rotation_deg is applied
  double fps = 0;             // the nominal rate (variable-rate streams: libav's best guess)
  double duration_s = 0;
  std::int64_t frame_count = 0;  // estimate: nb_frames or duration * fps
  int rotation_deg = 0;          // clockwise turn that makes the coded frames upright
};

/// The facts of `stream` in `ctx` (the container supplies a duration the stream lacks).
VideoInfo video_info(const AVFormatContext& ctx, const AVStream& stream);

}  // namespace persona::io
