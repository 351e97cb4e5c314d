// Decoding of one video stream into libav frames, in presentation order.
#pragma once

#include <string>

#include "io/media/libav.hpp"

namespace persona::io {

class VideoDecoder {
 public:
  /// A decoder for `stream`; `threads` = 0 lets libavcodec choose. `url` names the input
  /// in messages. Throws when no decoder exists for the codec.
  VideoDecoder(const AVStream& stream, const std::string& url, int threads = 0);

  /// Feeds one packet of the stream; nullptr signals the end and drains the decoder.
  /// Throws on a decode error, naming the URL.
  void send(const AVPacket* packet);
  /// The next decoded frame into `frame`; false when more input is needed or, after the
  /// end was signalled, when the decoder is drained. The frame's best_effort_timestamp is
  /// its pts in the stream's time base.
  bool receive(AVFrame* frame);

 private:
  std::string url_;
  CodecContextPtr ctx_;
};

}  // namespace persona::io
