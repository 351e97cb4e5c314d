#include "io/media/media_input.hpp"

#include <algorithm>
#include <cstdio>

namespace persona::io {

MediaInput::MediaInput(const std::string& url, int decoder_threads, std::function<bool()> stop,
                       double timeout_s)
    : demuxer_(url, std::move(stop), timeout_s),
      info_(video_info(demuxer_.context(), demuxer_.video_stream())),
      decoder_(demuxer_.video_stream(), demuxer_.url(), decoder_threads),
      to_bgr_(info_.rotation_deg,
              {demuxer_.video_stream().codecpar->width, demuxer_.video_stream().codecpar->height}) {
  const AVRational tb = demuxer_.video_stream().time_base;
  const double fps = info_.fps > 0 ? info_.fps : 25.0;
  frame_ticks_ = std::max<std::int64_t>(1, std::llround(tb.den / (fps * tb.num)));
}

std::vector<const AVStream*> MediaInput::audio_streams() const {
  std::vector<const AVStream*> out;
  const AVFormatContext& ctx = demuxer_.context();
  for (unsigned i = 0; i < ctx.nb_streams; ++i)
    if (ctx.streams[i]->codecpar->codec_type == AVMEDIA_TYPE_AUDIO) out.push_back(ctx.streams[i]);
  return out;
}

bool MediaInput::next_decoded() {
  const int video_index = demuxer_.video_stream().index;
  while (!decoder_.receive(frame_.get())) {
    if (drained_) return false;
    if (!demuxer_.read(packet_.get())) {
      decoder_.send(nullptr);
      drained_ = true;
      continue;
    }
    const AVStream& s = *demuxer_.context().streams[packet_->stream_index];
    if (packet_->stream_index == video_index)
      decoder_.send(packet_.get());
    else if (s.codecpar->codec_type == AVMEDIA_TYPE_AUDIO && on_audio_)
      on_audio_(*packet_);
    av_packet_unref(packet_.get());
  }
  return true;
}

bool MediaInput::read(DecodedFrame& out) {
  if (!next_decoded()) return false;
  const AVCodecParameters& coded = *demuxer_.video_stream().codecpar;
  if (!size_change_noted_ && (frame_->width != coded.width || frame_->height != coded.height)) {
    // The graph and the encoder are set up for one size: later sizes are scaled to it.
    size_change_noted_ = true;
    std::fprintf(stderr,
                 "persona: %s: the frame size changes to %dx%d at frame %lld; scaled to %dx%d\n",
                 url().c_str(), frame_->width, frame_->height, static_cast<long long>(frames_),
                 coded.width, coded.height);
  }
  ++frames_;
  to_bgr_.convert(*frame_, out.bgr);
  std::int64_t pts = frame_->best_effort_timestamp;
  // Encoders need strictly increasing pts: a missing one follows at the nominal rate,
  // a repeated one is nudged by a tick.
  if (last_pts_ != AV_NOPTS_VALUE) {
    if (pts == AV_NOPTS_VALUE) pts = last_pts_ + frame_ticks_;
    pts = std::max(pts, last_pts_ + 1);
  } else if (pts == AV_NOPTS_VALUE) {
    pts = 0;
  }
  out.pts = last_pts_ = pts;
  av_frame_unref(frame_.get());
  return true;
}

}  // namespace persona::io
