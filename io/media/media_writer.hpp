// The encoding half of `persona run`: BGR8 frames with their pts -> encoder -> muxer,
// with the input's audio packets copied alongside (re-encoded where the container cannot
// hold their codec). A file is written under a temporary
// name in its folder and renamed by finish(), so the final name only ever holds a
// complete, playable file. Every output is labelled as synthetic media.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "io/media/libav.hpp"

namespace persona::io {

/// How video is encoded ([encode] in the configuration).
struct EncodeSettings {
  std::string codec = "libx264";  // used where the container holds it; else the container's
  std::string preset = "veryfast";
  int crf = 20;
  std::string tune = "zerolatency";        // "" = none
  int threads = 0;                         // 0 = the encoder chooses
  std::string raw_pixel_format = "bgr24";  // for `-f rawvideo`
};

/// The video being written.
struct OutputVideo {
  int width = 0, height = 0;
  AVRational time_base{1, 1000000};  // of the pts given to write_video
  AVRational frame_rate{0, 1};       // nominal; 0/1 when unknown (variable)
  AVColorSpace color_space = AVCOL_SPC_UNSPECIFIED;
  AVColorRange color_range = AVCOL_RANGE_MPEG;
};

class MediaWriter {
 public:
  /// `url`: a file (container from its extension unless `format` names one: a libav
  /// muxer name, or "y4m"), or "-" for stdout (matroska unless `format` says otherwise).
  /// `audio`: input streams whose packets write_audio() will copy; where the container
  /// cannot hold one's codec it is re-encoded to the container's own (a note on stderr).
  MediaWriter(const std::string& url, const std::string& format, const EncodeSettings& settings,
              const OutputVideo& video, const std::vector<const AVStream*>& audio);
  ~MediaWriter();  // without finish(): the temporary file is removed
  MediaWriter(const MediaWriter&) = delete;
  MediaWriter& operator=(const MediaWriter&) = delete;

  /// Encodes one frame of the declared size; pts strictly increasing.
  void write_video(const cv::Mat& bgr, std::int64_t pts);
  /// Copies (or re-encodes) a packet of one of the `audio` streams. Safe to call from
  /// another thread than write_video (the muxer is locked), but from one thread only.
  void write_audio(const AVPacket& packet);
  /// Drains the encoder, writes the trailer and gives the file its final name; returns
  /// false, leaving whatever the name held, for a file that got no video frame (it would
  /// not play: a run stopped before its first frame).
  bool finish();

  /// What is written: "matroska / libx264 yuv420p" (for logs).
  std::string description() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace persona::io
