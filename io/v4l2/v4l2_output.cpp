#include "io/v4l2/v4l2_output.hpp"

#include <cerrno>
#include <cmath>
#include <cstring>
#include <stdexcept>

#include <fcntl.h>
#include <linux/videodev2.h>
#include <sys/ioctl.h>
#include <unistd.h>

#include "io/v4l2/pixel_format.hpp"

extern "C" {
#include <libavutil/imgutils.h>
}

namespace persona::io {
namespace {

AVPixelFormat checked_format(const std::string& device, const std::string& pixel_format) {
  const AVPixelFormat f = av_pixel_format(fourcc_code(pixel_format));
  if (f == AV_PIX_FMT_NONE)
    throw std::runtime_error(device + ": cannot write pixel format " + pixel_format);
  return f;
}

}  // namespace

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
  const auto fail = [&](const char* what) {
    const std::string why = std::strerror(errno);
    ::close(fd_);
    fd_ = -1;
    throw std::runtime_error(device + ": " + what + ": " + why);
  };
  v4l2_capability cap{};
  if (::ioctl(fd_, VIDIOC_QUERYCAP, &cap) < 0) fail("not a V4L2 device");
  const std::uint32_t caps =
      cap.capabilities & V4L2_CAP_DEVICE_CAPS ? cap.device_caps : cap.capabilities;
  if (!(caps & V4L2_CAP_VIDEO_OUTPUT)) {
    errno = ENOTSUP;
    fail("not a video output device");
  }
  if (!(caps & V4L2_CAP_READWRITE)) {
    errno = ENOTSUP;
    fail("does not accept written frames");
  }
  v4l2_format fmt{};
  fmt.type = V4L2_BUF_TYPE_VIDEO_OUTPUT;
  fmt.fmt.pix.width = static_cast<std::uint32_t>(width);
  fmt.fmt.pix.height = static_cast<std::uint32_t>(height);
  fmt.fmt.pix.pixelformat = fourcc_;
  fmt.fmt.pix.field = V4L2_FIELD_NONE;
  fmt.fmt.pix.colorspace = V4L2_COLORSPACE_SMPTE170M;
  if (::ioctl(fd_, VIDIOC_S_FMT, &fmt) < 0) fail("cannot set the output format");
  if (fmt.fmt.pix.pixelformat != fourcc_ || static_cast<int>(fmt.fmt.pix.width) != width ||
      static_cast<int>(fmt.fmt.pix.height) != height) {
    ::close(fd_);
    fd_ = -1;
    throw std::runtime_error(
        device + ": refuses " + std::to_string(width) + "x" + std::to_string(height) + " " +
        pixel_format + " (offers " + std::to_string(fmt.fmt.pix.width) + "x" +
        std::to_string(fmt.fmt.pix.height) + " " + fourcc_text(fmt.fmt.pix.pixelformat) + ")");
  }
  bytes_per_line_ = static_cast<int>(fmt.fmt.pix.bytesperline);
  buffer_.assign(fmt.fmt.pix.sizeimage, 0);
  v4l2_streamparm parm{};
  parm.type = V4L2_BUF_TYPE_VIDEO_OUTPUT;
  parm.parm.output.timeperframe = {1000, static_cast<std::uint32_t>(std::lround(fps * 1000))};
  ::ioctl(fd_, VIDIOC_S_PARM, &parm);  // advisory: readers see the rate if the driver keeps it
}

V4l2Output::~V4l2Output() {
  if (fd_ >= 0) ::close(fd_);
}

void V4l2Output::write(const cv::Mat& bgr) {
  from_bgr_.convert(bgr, *frame_);
  // Lay the planes out as V4L2 does: each plane's rows at the device's line pitch.
  AVFrame device{};
  wrap_v4l2_buffer(buffer_.data(), fourcc_, width_, height_, bytes_per_line_, device);
  av_image_copy(device.data, device.linesize, const_cast<const uint8_t**>(frame_->data),
                frame_->linesize, static_cast<AVPixelFormat>(frame_->format), width_, height_);
  const std::uint8_t* p = buffer_.data();
  std::size_t left = buffer_.size();
  while (left > 0) {
    const ssize_t n = ::write(fd_, p, left);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0 && errno == ENODEV) throw std::runtime_error(device_ + ": device disconnected");
    if (n < 0)
      throw std::runtime_error(device_ + ": cannot write a frame: " + std::strerror(errno));
    p += n;
    left -= static_cast<std::size_t>(n);
  }
}

}  // namespace persona::io
