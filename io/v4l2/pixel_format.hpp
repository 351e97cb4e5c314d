// V4L2 pixel formats: fourcc text <-> code, and the libav format with the same layout
// (so the libav converters serve V4L2 buffers too).
#pragma once

#include <cstdint>
#include <string>
#include <string_view>

#include "io/media/libav.hpp"

namespace persona::io {

/// "YUYV" -> V4L2_PIX_FMT_YUYV. Throws std::runtime_error unless `text` has 4 characters.
std::uint32_t fourcc_code(std::string_view text);
/// V4L2_PIX_FMT_YUYV -> "YUYV".
std::string fourcc_text(std::uint32_t code);
/// The libav format with the same memory layout; AV_PIX_FMT_NONE when persona has none.
AVPixelFormat av_pixel_format(std::uint32_t code);

/// Points `frame`'s planes into a V4L2 buffer of `format` (`bytes_per_line` of the first
/// plane; chroma planes follow it as V4L2 lays them out). No copy is made.
void wrap_v4l2_buffer(std::uint8_t* data, std::uint32_t code, int width, int height,
                      int bytes_per_line, AVFrame& frame);

}  // namespace persona::io
