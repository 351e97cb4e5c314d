// The streaming reader behind `persona run` and VideoReader: demux, decode the first
// video stream into upright BGR8 frames with their pts, and hand every audio packet to
// a handler (so it can be copied to the output untouched).
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "io/media/demuxer.hpp"
#include "io/media/picture_convert.hpp"
#include "io/media/video_decoder.hpp"
#include "io/media/video_info.hpp"

namespace persona::io {

/// One decoded video frame.
struct DecodedFrame {
  cv::Mat bgr;           // upright BGR8
  std::int64_t pts = 0;  // in the video stream's time base, strictly increasing
};

class MediaInput {
 public:
  /// See Demuxer for `url`, `stop` and `timeout_s`; `decoder_threads` = 0 lets libavcodec
  /// choose.
  explicit MediaInput(const std::string& url, int decoder_threads = 0,
                      std::function<bool()> stop = {}, double timeout_s = 0);

  const std::string& url() const { return demuxer_.url(); }
  const VideoInfo& info() const { return info_; }
  const AVStream& video_stream() const { return demuxer_.video_stream(); }
  /// The audio streams, in file order (what a MediaWriter copies).
  std::vector<const AVStream*> audio_streams() const;

  /// Receives each audio packet as it is read (before the video frames that follow it).
  void on_audio(std::function<void(const AVPacket&)> handler) { on_audio_ = std::move(handler); }

  /// The next video frame; false at the end of the input (a truncated file just ends).
  /// Frames are all of info()'s size: a stream whose frame size changes is scaled to its
  /// first (a note on stderr, once). Throws on a read or decode error, naming the URL.
  bool read(DecodedFrame& frame);
  /// True once read() ended at damage (a file cut short) rather than at a proper end.
  bool truncated() const { return demuxer_.truncated(); }

 private:
  bool next_decoded();

  Demuxer demuxer_;
  VideoInfo info_;
  VideoDecoder decoder_;
  BgrFromFrame to_bgr_;
  std::function<void(const AVPacket&)> on_audio_;
  PacketPtr packet_ = make_packet();
  FramePtr frame_ = make_frame();
  bool drained_ = false;
  bool size_change_noted_ = false;
  std::int64_t frames_ = 0;  // frames read so far
  std::int64_t last_pts_ = AV_NOPTS_VALUE;
  std::int64_t frame_ticks_;  // one nominal frame in stream ticks, for missing pts
};

}  // namespace persona::io
