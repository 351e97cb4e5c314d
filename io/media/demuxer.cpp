#include "io/media/demuxer.hpp"

#include <stdexcept>

namespace persona::io {

Demuxer::Demuxer(const std::string& url, std::function<bool()> stop)
    : url_(url), stop_(std::move(stop)) {
  ctx_ = avformat_alloc_context();
  if (!ctx_) throw std::bad_alloc();
  ctx_->interrupt_callback = {&Demuxer::interrupt_callback, this};
  // On failure avformat_open_input frees the context itself.
  av_check(avformat_open_input(&ctx_, av_url(url, false).c_str(), nullptr, nullptr), url,
           "cannot open");
  try {
    av_check(avformat_find_stream_info(ctx_, nullptr), url, "cannot read stream information");
    for (unsigned i = 0; i < ctx_->nb_streams; ++i) {
      const AVStream* s = ctx_->streams[i];
      if (s->codecpar->codec_type == AVMEDIA_TYPE_VIDEO &&
          !(s->disposition & AV_DISPOSITION_ATTACHED_PIC)) {
        video_index_ = static_cast<int>(i);
        break;
      }
    }
    if (video_index_ < 0) throw std::runtime_error(url + ": no video stream");
    if (ctx_->streams[video_index_]->codecpar->width <= 0)
      throw std::runtime_error(url +
                               ": the video has no frame size (an MP4 read from a pipe needs "
                               "its index at the front: ffmpeg -movflags +faststart)");
  } catch (...) {
    avformat_close_input(&ctx_);
    throw;
  }
}

Demuxer::~Demuxer() {
  avformat_close_input(&ctx_);
}

int Demuxer::interrupt_callback(void* self) {
  const auto& stop = static_cast<Demuxer*>(self)->stop_;
  return stop && stop() ? 1 : 0;
}

bool Demuxer::read(AVPacket* packet) {
  const int ret = av_read_frame(ctx_, packet);
  if (ret >= 0) {
    if (packet->stream_index == video_index_) ++video_packets_;
    return true;
  }
  if (ret == AVERROR_EXIT) return false;
  // A file cut short ends like a complete one: the frames before the damage count. It
  // shows as a read error at the end of the bytes, or as fewer frames than the index
  // (mp4) promised.
  const std::int64_t promised = ctx_->streams[video_index_]->nb_frames;
  if (ret == AVERROR_EOF || (ctx_->pb && ctx_->pb->eof_reached)) {
    truncated_ = ret != AVERROR_EOF || (promised > 0 && video_packets_ < promised);
    return false;
  }
  av_check(ret, url_, "cannot read");
  return false;
}

}  // namespace persona::io
