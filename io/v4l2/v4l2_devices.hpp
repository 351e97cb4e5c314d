// The V4L2 devices of this machine and what they offer (`persona devices`).
#pragma once

#include <string>
#include <vector>

namespace persona::io {

struct V4l2FormatInfo {
  std::string fourcc, description;
  std::vector<std::string> sizes;  // "640x480" each, or one "WxH-WxH" range
};

struct V4l2DeviceInfo {
  std::string path, card, driver;
  bool capture = false, output = false;
  std::vector<V4l2FormatInfo> capture_formats, output_formats;
};

/// Every /dev/videoN that answers VIDIOC_QUERYCAP, in N order.
std::vector<V4l2DeviceInfo> list_v4l2_devices();

}  // namespace persona::io
