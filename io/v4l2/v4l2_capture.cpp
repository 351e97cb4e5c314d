#include "io/v4l2/v4l2_capture.hpp"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <stdexcept>

#include <fcntl.h>
#include <libv4l2.h>
#include <linux/videodev2.h>
#include <poll.h>
#include <sys/mman.h>

#include "io/v4l2/pixel_format.hpp"

namespace persona::io {
namespace {

// Retries ioctls a signal interrupted (Ctrl-C reaches us while we wait on the camera).
int xioctl(int fd, unsigned long request, void* arg) {
  int r;
  do r = v4l2_ioctl(fd, request, arg);
  while (r < 0 && errno == EINTR);
  return r;
}

// How long one wait for a frame may block before the stop flag is looked at again.
constexpr int kPollMs = 100;

}  // namespace

void V4l2Capture::fail(const char* what) const {
  if (errno == ENODEV) throw std::runtime_error(device_ + ": device disconnected");
  throw std::runtime_error(device_ + ": " + what + ": " + std::strerror(errno));
}

V4l2Capture::V4l2Capture(const std::string& device, const CaptureRequest& req) : device_(device) {
  fd_ = v4l2_open(device.c_str(), O_RDWR | O_NONBLOCK);
  if (fd_ < 0) throw std::runtime_error(device + ": cannot open: " + std::strerror(errno));
  try {
    v4l2_capability cap{};
    if (xioctl(fd_, VIDIOC_QUERYCAP, &cap) < 0) fail("not a V4L2 device");
    const std::uint32_t caps =
        cap.capabilities & V4L2_CAP_DEVICE_CAPS ? cap.device_caps : cap.capabilities;
    if (!(caps & V4L2_CAP_VIDEO_CAPTURE))
      throw std::runtime_error(device + ": not a video capture device");
    if (!(caps & V4L2_CAP_STREAMING))
      throw std::runtime_error(device + ": does not support streaming I/O");

    v4l2_format fmt{};
    fmt.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    fmt.fmt.pix.width = static_cast<std::uint32_t>(req.width);
    fmt.fmt.pix.height = static_cast<std::uint32_t>(req.height);
    fmt.fmt.pix.pixelformat =
        req.pixel_format == "auto" ? V4L2_PIX_FMT_BGR24 : fourcc_code(req.pixel_format);
    fmt.fmt.pix.field = V4L2_FIELD_NONE;
    if (av_pixel_format(fmt.fmt.pix.pixelformat) == AV_PIX_FMT_NONE)
      throw std::runtime_error(device + ": pixel format " + req.pixel_format +
                               " cannot be converted; use auto (libv4l2 converts it)");
    const std::uint32_t wanted = fmt.fmt.pix.pixelformat;
    if (xioctl(fd_, VIDIOC_S_FMT, &fmt) < 0) fail("cannot set the format");
    if (fmt.fmt.pix.pixelformat != wanted)
      throw std::runtime_error(device + ": pixel format " + fourcc_text(wanted) +
                               " not available (the device offers " +
                               fourcc_text(fmt.fmt.pix.pixelformat) + ")");
    fourcc_ = fmt.fmt.pix.pixelformat;
    format_.width = static_cast<int>(fmt.fmt.pix.width);
    format_.height = static_cast<int>(fmt.fmt.pix.height);
    format_.pixel_format = fourcc_text(fourcc_);
    bytes_per_line_ = static_cast<int>(fmt.fmt.pix.bytesperline);

    v4l2_streamparm parm{};
    parm.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    parm.parm.capture.timeperframe = {1000,
                                      static_cast<std::uint32_t>(std::lround(req.fps * 1000))};
    // Not every driver lets the rate be chosen: then it is whatever it reports.
    xioctl(fd_, VIDIOC_S_PARM, &parm);
    if (xioctl(fd_, VIDIOC_G_PARM, &parm) == 0 && parm.parm.capture.timeperframe.numerator > 0)
      format_.fps = static_cast<double>(parm.parm.capture.timeperframe.denominator) /
                    parm.parm.capture.timeperframe.numerator;

    v4l2_requestbuffers rb{};
    rb.count = static_cast<std::uint32_t>(req.buffers);
    rb.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    rb.memory = V4L2_MEMORY_MMAP;
    if (xioctl(fd_, VIDIOC_REQBUFS, &rb) < 0) fail("cannot allocate buffers");
    for (std::uint32_t i = 0; i < rb.count; ++i) {
      v4l2_buffer b{};
      b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      b.memory = V4L2_MEMORY_MMAP;
      b.index = i;
      if (xioctl(fd_, VIDIOC_QUERYBUF, &b) < 0) fail("cannot query a buffer");
      void* p = v4l2_mmap(nullptr, b.length, PROT_READ | PROT_WRITE, MAP_SHARED, fd_, b.m.offset);
      if (p == MAP_FAILED) fail("cannot map a buffer");
      buffers_.push_back({p, b.length});
      if (xioctl(fd_, VIDIOC_QBUF, &b) < 0) fail("cannot queue a buffer");
    }
    v4l2_buf_type type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (xioctl(fd_, VIDIOC_STREAMON, &type) < 0) fail("cannot start streaming");
    streaming_ = true;
  } catch (...) {
    close();
    throw;
  }
}

V4l2Capture::~V4l2Capture() {
  close();
}

void V4l2Capture::close() {
  if (fd_ < 0) return;
  if (streaming_) {
    v4l2_buf_type type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    xioctl(fd_, VIDIOC_STREAMOFF, &type);
  }
  for (const Buffer& b : buffers_) v4l2_munmap(b.data, b.length);
  buffers_.clear();
  v4l2_close(fd_);
  fd_ = -1;
}

bool V4l2Capture::read(cv::Mat& bgr, std::chrono::steady_clock::time_point& timestamp,
                       const std::function<bool()>& stop) {
  v4l2_buffer b{};
  for (;;) {
    if (stop && stop()) return false;
    pollfd p{fd_, POLLIN, 0};
    const int r = ::poll(&p, 1, kPollMs);
    if (r < 0 && errno != EINTR) fail("cannot wait for a frame");
    if (r > 0 && (p.revents & (POLLERR | POLLHUP | POLLNVAL)) && !(p.revents & POLLIN)) {
      errno = ENODEV;
      fail("device error");
    }
    if (r <= 0) continue;
    b = {};
    b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    b.memory = V4L2_MEMORY_MMAP;
    if (xioctl(fd_, VIDIOC_DQBUF, &b) == 0) break;
    if (errno != EAGAIN) fail("cannot dequeue a frame");
  }
  // The kernel's capture time, unless the driver stamps a time still ahead of the dequeue
  // (vivid stamps when a frame is due, not when it was filled): a frame cannot arrive
  // after it was handed over.
  const auto dequeued = std::chrono::steady_clock::now();
  const bool monotonic =
      (b.flags & V4L2_BUF_FLAG_TIMESTAMP_MASK) == V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC;
  const auto stamped = std::chrono::steady_clock::time_point(
      std::chrono::duration_cast<std::chrono::steady_clock::duration>(
          std::chrono::seconds(b.timestamp.tv_sec) +
          std::chrono::microseconds(b.timestamp.tv_usec)));
  timestamp = monotonic ? std::min(stamped, dequeued) : dequeued;
  wrap_v4l2_buffer(static_cast<std::uint8_t*>(buffers_[b.index].data), fourcc_, format_.width,
                   format_.height, bytes_per_line_, *wrapped_);
  to_bgr_.convert(*wrapped_, bgr);
  if (xioctl(fd_, VIDIOC_QBUF, &b) < 0) fail("cannot requeue a frame");
  return true;
}

}  // namespace persona::io
