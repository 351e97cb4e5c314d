// A V4L2 output device (v4l2loopback as a virtual camera, vivid's output): the format is
// set before anything else (v4l2loopback requires it), then frames stream out through
// mmap buffers (what every output driver supports; vivid refuses write()).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "io/media/picture_convert.hpp"

namespace persona::io {

class V4l2Output {
 public:
  /// Opens `device` and sets the format. Throws std::runtime_error naming the device when
  /// it is not an output device or refuses the format.
  V4l2Output(const std::string& device, int width, int height, double fps,
             const std::string& pixel_format);
  ~V4l2Output();
  V4l2Output(const V4l2Output&) = delete;
  V4l2Output& operator=(const V4l2Output&) = delete;

  /// Writes one BGR8 frame of the size given. Throws when the device fails or disappears.
  void write(const cv::Mat& bgr);

 private:
  [[noreturn]] void fail(const char* what);
  void close();

  std::string device_;
  int fd_ = -1;
  int width_, height_, bytes_per_line_ = 0;
  std::uint32_t fourcc_, image_size_ = 0;
  struct Buffer {
    void* data;
    std::size_t length;
  };
  std::vector<Buffer> buffers_;
  std::size_t never_queued_ = 0;  // buffers not yet handed to the driver: used first
  bool streaming_ = false;
  FrameFromBgr from_bgr_;
  FramePtr frame_ = make_frame();
};

}  // namespace persona::io
