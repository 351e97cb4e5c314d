#include "io/media/video_decoder.hpp"

#include <stdexcept>

namespace persona::io {

VideoDecoder::VideoDecoder(const AVStream& stream, const std::string& url, int threads)
    : url_(url) {
  const AVCodec* codec = avcodec_find_decoder(stream.codecpar->codec_id);
  if (!codec)
    throw std::runtime_error(url + ": no decoder for video codec " +
                             avcodec_get_name(stream.codecpar->codec_id));
  ctx_.reset(avcodec_alloc_context3(codec));
  if (!ctx_) throw std::bad_alloc();
  av_check(avcodec_parameters_to_context(ctx_.get(), stream.codecpar), url, "video decoder");
  ctx_->pkt_timebase = stream.time_base;
  ctx_->thread_count = threads;
  av_check(avcodec_open2(ctx_.get(), codec, nullptr), url, "cannot open video decoder");
}

void VideoDecoder::send(const AVPacket* packet) {
  const int ret = avcodec_send_packet(ctx_.get(), packet);
  // EOF: already drained (a second end signal is harmless).
  if (ret == AVERROR_EOF) return;
  av_check(ret, url_, "cannot decode video");
}

bool VideoDecoder::receive(AVFrame* frame) {
  const int ret = avcodec_receive_frame(ctx_.get(), frame);
  if (ret == AVERROR(EAGAIN) || ret == AVERROR_EOF) return false;
  av_check(ret, url_, "cannot decode video");
  return true;
}

}  // namespace persona::io
