#include "io/media/video_info.hpp"

#include <cmath>

extern "C" {
#include <libavutil/display.h>
}

namespace persona::io {
namespace {

int rotation_of(const AVStream& stream) {
  const auto* matrix = reinterpret_cast<const std::int32_t*>(
      av_stream_get_side_data(&stream, AV_PKT_DATA_DISPLAYMATRIX, nullptr));
  if (!matrix) return 0;
  // The display matrix turns counter-clockwise; upright needs the opposite turn (as
  // ffmpeg's autorotation does).
  const double ccw = av_display_rotation_get(matrix);
  if (std::isnan(ccw)) return 0;
  const int cw = static_cast<int>(std::lround(-ccw / 90.0)) * 90;
  return ((cw % 360) + 360) % 360;
}

}  // namespace

VideoInfo video_info(const AVFormatContext& ctx, const AVStream& stream) {
  VideoInfo info;
  info.rotation_deg = rotation_of(stream);
  const bool swapped = info.rotation_deg == 90 || info.rotation_deg == 270;
  info.width = swapped ? stream.codecpar->height : stream.codecpar->width;
  info.height = swapped ? stream.codecpar->width : stream.codecpar->height;
  const AVRational rate = av_guess_frame_rate(const_cast<AVFormatContext*>(&ctx),
                                              const_cast<AVStream*>(&stream), nullptr);
  info.fps = rate.num > 0 && rate.den > 0 ? av_q2d(rate) : 0.0;
  if (stream.duration != AV_NOPTS_VALUE && stream.duration > 0)
    info.duration_s = static_cast<double>(stream.duration) * av_q2d(stream.time_base);
  else if (ctx.duration != AV_NOPTS_VALUE && ctx.duration > 0)
    info.duration_s = static_cast<double>(ctx.duration) / AV_TIME_BASE;
  info.frame_count = stream.nb_frames > 0
                         ? stream.nb_frames
                         : static_cast<std::int64_t>(std::lround(info.duration_s * info.fps));
  return info;
}

}  // namespace persona::io
