#include "io/v4l2/v4l2_output.hpp"

#include <cerrno>
#include <cmath>
#include <cstring>
#include <stdexcept>

#include <fcntl.h>
#include <linux/videodev2.h>
#include <sys/ioctl.h>
#include <sys/mman.h>
#include <unistd.h>

#include "io/v4l2/pixel_format.hpp"

extern "C" {
#include <libavutil/imgutils.h>
}

namespace persona::io {
namespace {

// Frames queued in the driver: enough to ride out a slow reader, few enough to add
// little latency.
constexpr std::uint32_t kBuffers = 4;

// Retries ioctls a signal interrupted.
int xioctl(int fd, unsigned long request, void* arg) {
  int r;
  do r = ::ioctl(fd, request, arg);
  while (r < 0 && errno == EINTR);
  return r;
}

AVPixelFormat checked_format(const std::string& device, const std::string& pixel_format) {
  const AVPixelFormat f = av_pixel_format(fourcc_code(pixel_format));
  if (f == AV_PIX_FMT_NONE)
    throw std::runtime_error(device + ": cannot write pixel format " + pixel_format);
  return f;
}

}  // namespace

void V4l2Output::fail(const char* what) {
  const std::string why =
      errno == ENODEV ? "device disconnected" : std::string(what) + ": " + std::strerror(errno);
  close();
  throw std::runtime_error(device_ + ": " + why);
}

V4l2Output::V4l2Output(const std::string& device, int width, int height, double fps,
                       const std::string& pixel_format)
    : device_(device),
      width_(width),
      height_(height),
      fourcc_(fourcc_code(pixel_format)),
      from_bgr_(width, height, checked_format(device, pixel_format), AVCOL_SPC_UNSPECIFIED,
                AVCOL_RANGE_MPEG) {
  fd_ = ::open(device.c_str(), O_RDWR);
  if (fd_ < 0) throw std::runtime_error(device + ": cannot open: " + std::strerror(errno));
  v4l2_capability cap{};
  if (xioctl(fd_, VIDIOC_QUERYCAP, &cap) < 0) fail("not a V4L2 device");
  const std::uint32_t caps =
      cap.capabilities & V4L2_CAP_DEVICE_CAPS ? cap.device_caps : cap.capabilities;
  if (!(caps & V4L2_CAP_VIDEO_OUTPUT) || !(caps & V4L2_CAP_STREAMING)) {
    close();
    throw std::runtime_error(device + ": not a video output device");
  }
  v4l2_format fmt{};
  fmt.type = V4L2_BUF_TYPE_VIDEO_OUTPUT;
  fmt.fmt.pix.width = static_cast<std::uint32_t>(width);
  fmt.fmt.pix.height = static_cast<std::uint32_t>(height);
  fmt.fmt.pix.pixelformat = fourcc_;
  fmt.fmt.pix.field = V4L2_FIELD_NONE;
  fmt.fmt.pix.colorspace = V4L2_COLORSPACE_SMPTE170M;
  if (xioctl(fd_, VIDIOC_S_FMT, &fmt) < 0) fail("cannot set the output format");
  if (fmt.fmt.pix.pixelformat != fourcc_ || static_cast<int>(fmt.fmt.pix.width) != width ||
      static_cast<int>(fmt.fmt.pix.height) != height) {
    close();
    throw std::runtime_error(
        device + ": refuses " + std::to_string(width) + "x" + std::to_string(height) + " " +
        pixel_format + " (offers " + std::to_string(fmt.fmt.pix.width) + "x" +
        std::to_string(fmt.fmt.pix.height) + " " + fourcc_text(fmt.fmt.pix.pixelformat) + ")");
  }
  bytes_per_line_ = static_cast<int>(fmt.fmt.pix.bytesperline);
  image_size_ = fmt.fmt.pix.sizeimage;
  v4l2_streamparm parm{};
  parm.type = V4L2_BUF_TYPE_VIDEO_OUTPUT;
  parm.parm.output.timeperframe = {1000, static_cast<std::uint32_t>(std::lround(fps * 1000))};
  xioctl(fd_, VIDIOC_S_PARM, &parm);  // advisory: readers see the rate if the driver keeps it

  v4l2_requestbuffers rb{};
  rb.count = kBuffers;
  rb.type = V4L2_BUF_TYPE_VIDEO_OUTPUT;
  rb.memory = V4L2_MEMORY_MMAP;
  if (xioctl(fd_, VIDIOC_REQBUFS, &rb) < 0 || rb.count == 0) fail("cannot allocate buffers");
  for (std::uint32_t i = 0; i < rb.count; ++i) {
    v4l2_buffer b{};
    b.type = V4L2_BUF_TYPE_VIDEO_OUTPUT;
    b.memory = V4L2_MEMORY_MMAP;
    b.index = i;
    if (xioctl(fd_, VIDIOC_QUERYBUF, &b) < 0) fail("cannot query a buffer");
    void* p = ::mmap(nullptr, b.length, PROT_READ | PROT_WRITE, MAP_SHARED, fd_, b.m.offset);
    if (p == MAP_FAILED) fail("cannot map a buffer");
    buffers_.push_back({p, b.length});
  }
}

V4l2Output::~V4l2Output() {
  close();
}

void V4l2Output::close() {
  if (fd_ < 0) return;
  if (streaming_) {
    v4l2_buf_type type = V4L2_BUF_TYPE_VIDEO_OUTPUT;
    xioctl(fd_, VIDIOC_STREAMOFF, &type);
  }
  for (const Buffer& b : buffers_) ::munmap(b.data, b.length);
  buffers_.clear();
  ::close(fd_);
  fd_ = -1;
}

void V4l2Output::write(const cv::Mat& bgr) {
  v4l2_buffer b{};
  b.type = V4L2_BUF_TYPE_VIDEO_OUTPUT;
  b.memory = V4L2_MEMORY_MMAP;
  if (never_queued_ < buffers_.size()) {
    b.index = static_cast<std::uint32_t>(never_queued_++);
  } else if (xioctl(fd_, VIDIOC_DQBUF, &b) < 0) {  // blocks until the driver frees one
    fail("cannot dequeue a buffer");
  }
  from_bgr_.convert(bgr, *frame_);
  // Lay the planes out as V4L2 does: each plane's rows at the device's line pitch.
  AVFrame device{};
  wrap_v4l2_buffer(static_cast<std::uint8_t*>(buffers_[b.index].data), fourcc_, width_, height_,
                   bytes_per_line_, device);
  av_image_copy(device.data, device.linesize, const_cast<const uint8_t**>(frame_->data),
                frame_->linesize, static_cast<AVPixelFormat>(frame_->format), width_, height_);
  b.bytesused = image_size_;
  b.field = V4L2_FIELD_NONE;
  if (xioctl(fd_, VIDIOC_QBUF, &b) < 0) fail("cannot queue a frame");
  if (!streaming_) {
    v4l2_buf_type type = V4L2_BUF_TYPE_VIDEO_OUTPUT;
    if (xioctl(fd_, VIDIOC_STREAMON, &type) < 0) fail("cannot start streaming");
    streaming_ = true;
  }
}

}  // namespace persona::io
