// A V4L2 camera through libv4l2 (which converts MJPEG and other camera formats when asked
// for BGR): format negotiation, mmap streaming, the kernel's buffer timestamps.
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "io/media/picture_convert.hpp"

namespace persona::io {

/// What to ask the camera for ([v4l2] in the configuration); it answers with the nearest.
struct CaptureRequest {
  int width = 640, height = 480;
  double fps = 30;
  std::string pixel_format = "auto";  // a fourcc, or "auto": BGR through libv4l2
  int buffers = 4;
};

/// What the camera agreed to.
struct CaptureFormat {
  int width = 0, height = 0;
  double fps = 0;            // 0 when the driver does not say
  std::string pixel_format;  // fourcc
};

class V4l2Capture {
 public:
  /// Opens `device`, negotiates and starts streaming. Throws std::runtime_error naming the
  /// device: not a capture device, format not available, ...
  V4l2Capture(const std::string& device, const CaptureRequest& request);
  ~V4l2Capture();
  V4l2Capture(const V4l2Capture&) = delete;
  V4l2Capture& operator=(const V4l2Capture&) = delete;

  const CaptureFormat& format() const { return format_; }

  /// Waits for the next frame: BGR8 into `bgr`, the kernel's capture time (CLOCK_MONOTONIC,
  /// steady_clock's; never later than the dequeue) into `timestamp`. Returns false when `stop`
  /// turned true while waiting. Throws when the device fails or disappears ("DEVICE: device
  /// disconnected").
  bool read(cv::Mat& bgr, std::chrono::steady_clock::time_point& timestamp,
            const std::function<bool()>& stop);

 private:
  [[noreturn]] void fail(const char* what) const;
  void close();

  std::string device_;
  int fd_ = -1;
  CaptureFormat format_;
  std::uint32_t fourcc_ = 0;
  int bytes_per_line_ = 0;
  struct Buffer {
    void* data;
    std::size_t length;
  };
  std::vector<Buffer> buffers_;
  bool streaming_ = false;
  BgrFromFrame to_bgr_;
  FramePtr wrapped_ = make_frame();
};

}  // namespace persona::io
