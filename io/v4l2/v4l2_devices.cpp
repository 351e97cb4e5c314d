#include "io/v4l2/v4l2_devices.hpp"

#include <algorithm>
#include <filesystem>

#include <fcntl.h>
#include <linux/videodev2.h>
#include <sys/ioctl.h>
#include <unistd.h>

#include "io/v4l2/pixel_format.hpp"

namespace persona::io {
namespace {

std::vector<std::string> frame_sizes(int fd, std::uint32_t fourcc) {
  std::vector<std::string> out;
  v4l2_frmsizeenum s{};
  s.pixel_format = fourcc;
  for (s.index = 0; ::ioctl(fd, VIDIOC_ENUM_FRAMESIZES, &s) == 0; ++s.index) {
    if (s.type == V4L2_FRMSIZE_TYPE_DISCRETE) {
      out.push_back(std::to_string(s.discrete.width) + "x" + std::to_string(s.discrete.height));
    } else {
      out.push_back(
          std::to_string(s.stepwise.min_width) + "x" + std::to_string(s.stepwise.min_height) + "-" +
          std::to_string(s.stepwise.max_width) + "x" + std::to_string(s.stepwise.max_height));
      break;
    }
  }
  return out;
}

std::vector<V4l2FormatInfo> formats(int fd, v4l2_buf_type type) {
  std::vector<V4l2FormatInfo> out;
  v4l2_fmtdesc d{};
  d.type = type;
  for (d.index = 0; ::ioctl(fd, VIDIOC_ENUM_FMT, &d) == 0; ++d.index)
    out.push_back({fourcc_text(d.pixelformat), reinterpret_cast<const char*>(d.description),
                   frame_sizes(fd, d.pixelformat)});
  return out;
}

}  // namespace

std::vector<V4l2DeviceInfo> list_v4l2_devices() {
  std::vector<std::pair<int, std::string>> paths;
  std::error_code ec;
  for (const auto& e : std::filesystem::directory_iterator("/dev", ec)) {
    const std::string name = e.path().filename().string();
    if (name.rfind("video", 0) == 0 && name.size() > 5 &&
        std::all_of(name.begin() + 5, name.end(), ::isdigit))
      paths.emplace_back(std::stoi(name.substr(5)), e.path().string());
  }
  std::sort(paths.begin(), paths.end());
  std::vector<V4l2DeviceInfo> out;
  for (const auto& [n, path] : paths) {
    const int fd = ::open(path.c_str(), O_RDWR | O_NONBLOCK);
    if (fd < 0) continue;
    v4l2_capability cap{};
    if (::ioctl(fd, VIDIOC_QUERYCAP, &cap) == 0) {
      const std::uint32_t caps =
          cap.capabilities & V4L2_CAP_DEVICE_CAPS ? cap.device_caps : cap.capabilities;
      V4l2DeviceInfo d;
      d.path = path;
      d.card = reinterpret_cast<const char*>(cap.card);
      d.driver = reinterpret_cast<const char*>(cap.driver);
      d.capture = caps & V4L2_CAP_VIDEO_CAPTURE;
      d.output = caps & V4L2_CAP_VIDEO_OUTPUT;
      if (d.capture) d.capture_formats = formats(fd, V4L2_BUF_TYPE_VIDEO_CAPTURE);
      if (d.output) d.output_formats = formats(fd, V4L2_BUF_TYPE_VIDEO_OUTPUT);
      if (d.capture || d.output) out.push_back(std::move(d));
    }
    ::close(fd);
  }
  return out;
}

}  // namespace persona::io
