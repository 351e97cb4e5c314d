#include "io/media/demuxer.hpp"

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <stdexcept>

#include <poll.h>
#include <unistd.h>

namespace persona::io {
namespace {

constexpr int kStdinBuffer = 1 << 16;
constexpr int kPollMs = 100;  // how often a quiet stdin looks at the stop flag and the clock

}  // namespace

void Demuxer::AvioFree::operator()(AVIOContext* c) const {
  av_freep(&c->buffer);
  avio_context_free(&c);
}

Demuxer::Demuxer(const std::string& url, std::function<bool()> stop, double timeout_s)
    : url_(url == "-" ? "stdin" : url),
      stop_(std::move(stop)),
      timeout_(timeout_s),
      waiting_since_(std::chrono::steady_clock::now()) {
  ctx_ = avformat_alloc_context();
  if (!ctx_) throw std::bad_alloc();
  ctx_->interrupt_callback = {&Demuxer::interrupt_callback, this};
  if (url == "-") {
    auto* buffer = static_cast<unsigned char*>(av_malloc(kStdinBuffer));
    AVIOContext* io = buffer ? avio_alloc_context(buffer, kStdinBuffer, 0, this,
                                                  &Demuxer::read_stdin, nullptr, nullptr)
                             : nullptr;
    if (!io) {
      av_free(buffer);
      avformat_free_context(ctx_);
      throw std::bad_alloc();
    }
    stdin_io_.reset(io);
    ctx_->pb = io;
  }
  // On failure avformat_open_input frees the context itself (not a custom stdin_io_).
  check(avformat_open_input(&ctx_, av_url(url, false).c_str(), nullptr, nullptr), "cannot open");
  try {
    check(avformat_find_stream_info(ctx_, nullptr), "cannot read stream information");
    for (unsigned i = 0; i < ctx_->nb_streams; ++i) {
      const AVStream* s = ctx_->streams[i];
      if (s->codecpar->codec_type == AVMEDIA_TYPE_VIDEO &&
          !(s->disposition & AV_DISPOSITION_ATTACHED_PIC)) {
        video_index_ = static_cast<int>(i);
        break;
      }
    }
    if (video_index_ < 0) throw std::runtime_error(url_ + ": no video stream");
    if (ctx_->streams[video_index_]->codecpar->width <= 0)
      throw std::runtime_error(url_ +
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
  Demuxer& d = *static_cast<Demuxer*>(self);
  if (d.stop_ && d.stop_()) return 1;
  if (d.timeout_.count() <= 0) return 0;
  // Any new byte restarts the clock: the timeout is for silence, not for slow inputs.
  const std::int64_t bytes = d.ctx_->pb ? d.ctx_->pb->bytes_read : 0;
  const auto now = std::chrono::steady_clock::now();
  if (bytes != d.bytes_seen_) {
    d.bytes_seen_ = bytes;
    d.waiting_since_ = now;
  }
  if (now - d.waiting_since_ > d.timeout_) d.timed_out_ = true;
  return d.timed_out_ ? 1 : 0;
}

int Demuxer::read_stdin(void* self, std::uint8_t* buffer, int size) {
  for (;;) {
    pollfd p{STDIN_FILENO, POLLIN, 0};
    const int ready = ::poll(&p, 1, kPollMs);
    if (ready > 0) {
      const ssize_t n = ::read(STDIN_FILENO, buffer, static_cast<std::size_t>(size));
      if (n > 0) return static_cast<int>(n);
      if (n == 0) return AVERROR_EOF;
      if (errno != EINTR && errno != EAGAIN) return AVERROR(errno);
    } else if (ready < 0 && errno != EINTR) {
      return AVERROR(errno);
    }
    if (interrupt_callback(self)) return AVERROR_EXIT;
  }
}

void Demuxer::check(int ret, const char* what) const {
  if (ret >= 0) return;
  if (timed_out_) {
    char seconds[32];
    std::snprintf(seconds, sizeof seconds, "%g", timeout_.count());
    throw std::runtime_error(url_ + ": no data for " + seconds +
                             " s; the input stalled (run.input_timeout_s)");
  }
  if (ret == AVERROR_EOF) throw std::runtime_error(url_ + ": " + what + ": no media data in it");
  av_check(ret, url_, what);
}

void Demuxer::continue_timeline(AVPacket& p) {
  if (p.dts == AV_NOPTS_VALUE) return;
  if (static_cast<std::size_t>(p.stream_index) >= last_dts_.size()) {
    // Sized on the first packet, and again for a stream that appears later.
    last_dts_.resize(std::max<std::size_t>(ctx_->nb_streams, p.stream_index + 1), AV_NOPTS_VALUE);
    last_step_.resize(last_dts_.size(), 0);
  }
  const AVRational tb = ctx_->streams[p.stream_index]->time_base;
  std::int64_t dts = av_rescale_q(p.dts, tb, AV_TIME_BASE_Q) + offset_us_;
  std::int64_t& last = last_dts_[p.stream_index];
  if (last != AV_NOPTS_VALUE && dts < last) {
    // Backwards: a restart. The new part begins where the latest stream ended.
    offset_us_ += end_us_ - dts;
    dts = end_us_;
  }
  const std::int64_t shift = av_rescale_q(offset_us_, AV_TIME_BASE_Q, tb);
  p.dts += shift;
  if (p.pts != AV_NOPTS_VALUE) p.pts += shift;
  // A packet without a duration (video in MPEG-TS) lasts as long as the step before it.
  std::int64_t& step = last_step_[p.stream_index];
  if (last != AV_NOPTS_VALUE && dts > last) step = dts - last;
  last = dts;
  end_us_ = std::max(end_us_,
                     dts + (p.duration > 0 ? av_rescale_q(p.duration, tb, AV_TIME_BASE_Q) : step));
}

bool Demuxer::read(AVPacket* packet) {
  waiting_since_ = std::chrono::steady_clock::now();
  const int ret = av_read_frame(ctx_, packet);
  if (ret >= 0) {
    if (packet->stream_index == video_index_) ++video_packets_;
    if (ctx_->iformat->flags & AVFMT_TS_DISCONT) continue_timeline(*packet);
    return true;
  }
  if (ret == AVERROR_EXIT && !timed_out_) return false;
  // A file cut short ends like a complete one: the frames before the damage count. It
  // shows as a read error at the end of the bytes, or as fewer frames than the index
  // (mp4) promised.
  const std::int64_t promised = ctx_->streams[video_index_]->nb_frames;
  if (!timed_out_ && (ret == AVERROR_EOF || (ctx_->pb && ctx_->pb->eof_reached))) {
    truncated_ = ret != AVERROR_EOF || (promised > 0 && video_packets_ < promised);
    return false;
  }
  check(ret, "cannot read");
  return false;
}

}  // namespace persona::io
