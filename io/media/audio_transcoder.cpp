#include "io/media/audio_transcoder.hpp"

#include <algorithm>
#include <stdexcept>

namespace persona::io {
namespace {

// The smallest supported rate at or above the input's (no loss), else the highest.
int choose_sample_rate(const AVCodec& c, int input_rate) {
  if (!c.supported_samplerates) return input_rate;
  int best = 0, highest = 0;
  for (const int* r = c.supported_samplerates; *r; ++r) {
    if (*r >= input_rate && (best == 0 || *r < best)) best = *r;
    if (*r > highest) highest = *r;
  }
  return best ? best : highest;
}

}  // namespace

AudioTranscoder::AudioTranscoder(const AVStream& in, const AVCodec& encoder, bool global_header,
                                 const std::string& url)
    : url_(url), in_time_base_(in.time_base) {
  const AVCodec* decoder = avcodec_find_decoder(in.codecpar->codec_id);
  if (!decoder)
    throw std::runtime_error(url + ": no decoder for the input's " +
                             avcodec_get_name(in.codecpar->codec_id) + " audio");
  dec_.reset(avcodec_alloc_context3(decoder));
  enc_.reset(avcodec_alloc_context3(&encoder));
  if (!dec_ || !enc_) throw std::bad_alloc();
  av_check(avcodec_parameters_to_context(dec_.get(), in.codecpar), url, "audio decoder");
  dec_->pkt_timebase = in.time_base;
  av_check(avcodec_open2(dec_.get(), decoder, nullptr), url, "cannot open the audio decoder");
  // Some files leave the layout unspecified; the encoder needs a real one.
  if (dec_->ch_layout.order == AV_CHANNEL_ORDER_UNSPEC)
    av_channel_layout_default(&dec_->ch_layout, dec_->ch_layout.nb_channels);

  enc_->sample_rate = choose_sample_rate(encoder, dec_->sample_rate);
  enc_->sample_fmt = encoder.sample_fmts ? encoder.sample_fmts[0] : dec_->sample_fmt;
  av_check(av_channel_layout_copy(&enc_->ch_layout, &dec_->ch_layout), url, "audio layout");
  enc_->time_base = {1, enc_->sample_rate};
  if (global_header) enc_->flags |= AV_CODEC_FLAG_GLOBAL_HEADER;
  av_check(avcodec_open2(enc_.get(), &encoder, nullptr), url, "cannot open the audio encoder");
  // Encoders that take any frame size get libav's usual 1024 samples.
  frame_size_ = enc_->frame_size > 0 ? enc_->frame_size : 1024;

  av_check(swr_alloc_set_opts2(&swr_, &enc_->ch_layout, enc_->sample_fmt, enc_->sample_rate,
                               &dec_->ch_layout, dec_->sample_fmt, dec_->sample_rate, 0, nullptr),
           url, "audio resampler");
  av_check(swr_init(swr_), url, "audio resampler");
  fifo_ = av_audio_fifo_alloc(enc_->sample_fmt, enc_->ch_layout.nb_channels, frame_size_);
  if (!fifo_) throw std::bad_alloc();
}

AudioTranscoder::~AudioTranscoder() {
  swr_free(&swr_);
  if (fifo_) av_audio_fifo_free(fifo_);
}

void AudioTranscoder::transcode(const AVPacket* packet,
                                const std::function<void(AVPacket&)>& emit) {
  const int sent = avcodec_send_packet(dec_.get(), packet);
  // A damaged packet is skipped, as players do; the rest of the audio still comes out.
  if (sent == AVERROR_INVALIDDATA) return;
  av_check(sent, url_, "cannot decode audio");
  for (;;) {
    const int ret = avcodec_receive_frame(dec_.get(), decoded_.get());
    if (ret == AVERROR(EAGAIN) || ret == AVERROR_EOF) break;
    if (ret == AVERROR_INVALIDDATA) continue;
    av_check(ret, url_, "cannot decode audio");
    if (next_pts_ == AV_NOPTS_VALUE) {
      // The output starts where the input's audio starts.
      const std::int64_t t = decoded_->best_effort_timestamp;
      next_pts_ = t == AV_NOPTS_VALUE ? 0 : av_rescale_q(t, in_time_base_, enc_->time_base);
    }
    FramePtr resampled = make_frame();
    resampled->format = enc_->sample_fmt;
    resampled->sample_rate = enc_->sample_rate;
    av_check(av_channel_layout_copy(&resampled->ch_layout, &enc_->ch_layout), url_, "audio");
    resampled->nb_samples = swr_get_out_samples(swr_, decoded_->nb_samples);
    av_check(av_frame_get_buffer(resampled.get(), 0), url_, "audio buffer");
    const int n = av_check(swr_convert(swr_, resampled->data, resampled->nb_samples,
                                       const_cast<const std::uint8_t**>(decoded_->extended_data),
                                       decoded_->nb_samples),
                           url_, "cannot resample audio");
    av_frame_unref(decoded_.get());
    if (av_audio_fifo_write(fifo_, reinterpret_cast<void**>(resampled->data), n) < n)
      throw std::bad_alloc();
    encode_from_fifo(false, emit);
  }
  if (packet) return;
  // The end: what the resampler holds back, the last partial frame, the encoder's delay.
  FramePtr tail = make_frame();
  tail->format = enc_->sample_fmt;
  av_check(av_channel_layout_copy(&tail->ch_layout, &enc_->ch_layout), url_, "audio");
  tail->nb_samples = frame_size_;
  av_check(av_frame_get_buffer(tail.get(), 0), url_, "audio buffer");
  for (int n; (n = swr_convert(swr_, tail->data, tail->nb_samples, nullptr, 0)) > 0;)
    if (av_audio_fifo_write(fifo_, reinterpret_cast<void**>(tail->data), n) < n)
      throw std::bad_alloc();
  if (next_pts_ == AV_NOPTS_VALUE) next_pts_ = 0;
  encode_from_fifo(true, emit);
  av_check(avcodec_send_frame(enc_.get(), nullptr), url_, "cannot encode audio");
  receive_packets(emit);
}

// Whole encoder frames from the FIFO; with `flush`, the remainder too (padded with silence
// for encoders that take no short last frame).
void AudioTranscoder::encode_from_fifo(bool flush, const std::function<void(AVPacket&)>& emit) {
  for (int left; (left = av_audio_fifo_size(fifo_)) >= frame_size_ || (flush && left > 0);) {
    const int n = std::min(left, frame_size_);
    const bool pad = n < frame_size_ &&
                     !(enc_->codec->capabilities & AV_CODEC_CAP_SMALL_LAST_FRAME) &&
                     !(enc_->codec->capabilities & AV_CODEC_CAP_VARIABLE_FRAME_SIZE);
    FramePtr f = make_frame();
    f->format = enc_->sample_fmt;
    f->sample_rate = enc_->sample_rate;
    av_check(av_channel_layout_copy(&f->ch_layout, &enc_->ch_layout), url_, "audio");
    f->nb_samples = pad ? frame_size_ : n;
    av_check(av_frame_get_buffer(f.get(), 0), url_, "audio buffer");
    if (pad)
      av_samples_set_silence(f->data, 0, frame_size_, f->ch_layout.nb_channels, enc_->sample_fmt);
    av_audio_fifo_read(fifo_, reinterpret_cast<void**>(f->data), n);
    f->pts = next_pts_;
    next_pts_ += n;
    av_check(avcodec_send_frame(enc_.get(), f.get()), url_, "cannot encode audio");
    receive_packets(emit);
  }
}

void AudioTranscoder::receive_packets(const std::function<void(AVPacket&)>& emit) {
  for (;;) {
    const int ret = avcodec_receive_packet(enc_.get(), packet_.get());
    if (ret == AVERROR(EAGAIN) || ret == AVERROR_EOF) return;
    av_check(ret, url_, "cannot encode audio");
    emit(*packet_);
    av_packet_unref(packet_.get());
  }
}

}  // namespace persona::io
