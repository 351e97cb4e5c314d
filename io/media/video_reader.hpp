// The simple way to get the frames of a video: the first video stream of any file or
// URL libavformat opens, decoded in order into upright BGR8 images. The streaming
// source of `persona run` is built from the same parts (Demuxer, VideoDecoder).
#pragma once

#include <memory>
#include <string>

#include <opencv2/core.hpp>

#include "io/media/video_info.hpp"

namespace persona::io {

class VideoReader {
 public:
  /// Throws std::runtime_error("URL: problem") naming the file.
  explicit VideoReader(const std::string& url);
  ~VideoReader();
  VideoReader(const VideoReader&) = delete;
  VideoReader& operator=(const VideoReader&) = delete;

  const VideoInfo& info() const;
  /// The next frame, rotation metadata applied. False at the end of the stream; a
  /// truncated file just ends. Throws on a decode error, naming the file.
  bool read(cv::Mat& bgr, double* pts_seconds = nullptr);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace persona::io
