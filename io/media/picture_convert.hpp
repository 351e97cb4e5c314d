// Conversion between libav frames (any pixel format) and the BGR8 images the filters
// work on. Each converter caches its swscale context for the frame geometry it sees.
#pragma once

#include <opencv2/core.hpp>

#include "io/media/libav.hpp"

namespace persona::io {

/// libav frame -> BGR8 image, turned upright by `rotation_deg` (clockwise: 0, 90, 180, 270).
/// `coded_size`, when given, is the size every frame is scaled to before the turn (a stream
/// whose frames change size mid-way keeps its first); empty: each frame keeps its own.
class BgrFromFrame {
 public:
  explicit BgrFromFrame(int rotation_deg = 0, cv::Size coded_size = {});
  void convert(const AVFrame& frame, cv::Mat& bgr);

 private:
  int rotation_deg_;
  cv::Size coded_size_;
  SwsPtr sws_;
  int width_ = 0, height_ = 0, format_ = -1;
  cv::Mat unrotated_;
};

/// BGR8 image -> libav frame of a fixed size, pixel format and colour space (an encoder's).
class FrameFromBgr {
 public:
  FrameFromBgr(int width, int height, AVPixelFormat format, AVColorSpace space, AVColorRange range);
  /// Fills `frame` (allocating its buffers) from `bgr`, which must have the fixed size.
  void convert(const cv::Mat& bgr, AVFrame& frame);

 private:
  int width_, height_;
  AVPixelFormat format_;
  AVColorSpace space_;
  AVColorRange range_;
  SwsPtr sws_;
};

}  // namespace persona::io
