// Audio re-encoding for a container that cannot hold the input's codec (AAC into WebM):
// decode -> resample (libswresample) -> encode in the encoder's frame size, timestamps
// carried over from the input so the audio stays in step with the video.
#pragma once

#include <cstdint>
#include <functional>
#include <string>

extern "C" {
#include <libavutil/audio_fifo.h>
#include <libswresample/swresample.h>
}

#include "io/media/libav.hpp"

namespace persona::io {

class AudioTranscoder {
 public:
  /// Decodes `in`'s packets and encodes them with `encoder` (its first sample format, the
  /// nearest sample rate it supports, the input's channels). `global_header`: the
  /// container wants codec headers out of band. `url` names the output in errors.
  AudioTranscoder(const AVStream& in, const AVCodec& encoder, bool global_header,
                  const std::string& url);
  ~AudioTranscoder();
  AudioTranscoder(const AudioTranscoder&) = delete;
  AudioTranscoder& operator=(const AudioTranscoder&) = delete;

  /// The open encoder (its parameters and time base describe the output stream).
  const AVCodecContext& encoder() const { return *enc_; }

  /// Feeds one packet of `in` (nullptr: the end, everything is drained) and hands each
  /// encoded packet, in encoder().time_base, to `emit`.
  void transcode(const AVPacket* packet, const std::function<void(AVPacket&)>& emit);

 private:
  void encode_from_fifo(bool flush, const std::function<void(AVPacket&)>& emit);
  void receive_packets(const std::function<void(AVPacket&)>& emit);

  std::string url_;
  AVRational in_time_base_;
  CodecContextPtr dec_, enc_;
  SwrContext* swr_ = nullptr;
  AVAudioFifo* fifo_ = nullptr;
  FramePtr decoded_ = make_frame();
  PacketPtr packet_ = make_packet();
  int frame_size_ = 0;
  std::int64_t next_pts_ = AV_NOPTS_VALUE;  // in the encoder's time base
};

}  // namespace persona::io
