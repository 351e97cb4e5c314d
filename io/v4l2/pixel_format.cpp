#include "io/v4l2/pixel_format.hpp"

#include <stdexcept>

#include <linux/videodev2.h>

namespace persona::io {

std::uint32_t fourcc_code(std::string_view t) {
  if (t.size() != 4)
    throw std::runtime_error("pixel format '" + std::string(t) + "' is not a fourcc like YUYV");
  return v4l2_fourcc(t[0], t[1], t[2], t[3]);
}

std::string fourcc_text(std::uint32_t c) {
  return {static_cast<char>(c & 0xff), static_cast<char>((c >> 8) & 0xff),
          static_cast<char>((c >> 16) & 0xff), static_cast<char>((c >> 24) & 0xff)};
}

AVPixelFormat av_pixel_format(std::uint32_t c) {
  switch (c) {
    case V4L2_PIX_FMT_YUYV:
      return AV_PIX_FMT_YUYV422;
    case V4L2_PIX_FMT_UYVY:
      return AV_PIX_FMT_UYVY422;
    case V4L2_PIX_FMT_NV12:
      return AV_PIX_FMT_NV12;
    case V4L2_PIX_FMT_YUV420:
      return AV_PIX_FMT_YUV420P;
    case V4L2_PIX_FMT_RGB24:
      return AV_PIX_FMT_RGB24;
    case V4L2_PIX_FMT_BGR24:
      return AV_PIX_FMT_BGR24;
    case V4L2_PIX_FMT_GREY:
      return AV_PIX_FMT_GRAY8;
    default:
      return AV_PIX_FMT_NONE;
  }
}

void wrap_v4l2_buffer(std::uint8_t* data, std::uint32_t code, int width, int height,
                      int bytes_per_line, AVFrame& frame) {
  frame.width = width;
  frame.height = height;
  frame.format = av_pixel_format(code);
  frame.data[0] = data;
  frame.linesize[0] = bytes_per_line;
  const int luma = bytes_per_line * height;
  if (code == V4L2_PIX_FMT_NV12) {
    frame.data[1] = data + luma;
    frame.linesize[1] = bytes_per_line;
  } else if (code == V4L2_PIX_FMT_YUV420) {
    frame.data[1] = data + luma;
    frame.linesize[1] = bytes_per_line / 2;
    frame.data[2] = frame.data[1] + (bytes_per_line / 2) * ((height + 1) / 2);
    frame.linesize[2] = bytes_per_line / 2;
  }
}

}  // namespace persona::io
