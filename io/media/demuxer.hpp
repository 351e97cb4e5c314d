// An opened media input (file, URL or "-" for stdin): its streams and their packets in
// file order. The reading half shared by VideoReader and the streaming source.
#pragma once

#include <cstdint>
#include <functional>
#include <string>

#include "io/media/libav.hpp"

namespace persona::io {

class Demuxer {
 public:
  /// Opens `url` and probes its streams. Throws std::runtime_error("URL: problem") when
  /// it cannot be opened, is not media, or has no video stream. While `stop` returns
  /// true, blocking reads give up and the input ends: a stopped run must not wait for a
  /// pipe that never delivers again.
  explicit Demuxer(const std::string& url, std::function<bool()> stop = {});
  ~Demuxer();
  Demuxer(const Demuxer&) = delete;
  Demuxer& operator=(const Demuxer&) = delete;

  const std::string& url() const { return url_; }
  AVFormatContext& context() const { return *ctx_; }
  /// The first video stream that is not a cover picture.
  const AVStream& video_stream() const { return *ctx_->streams[video_index_]; }

  /// The next packet of any stream. False at the end of the input; a truncated file
  /// just ends there. Throws on a read error, naming the URL.
  bool read(AVPacket* packet);
  /// True once read() ended at damage (a file cut short) rather than at a proper end.
  bool truncated() const { return truncated_; }

 private:
  static int interrupt_callback(void* self);

  std::string url_;
  AVFormatContext* ctx_ = nullptr;
  int video_index_ = -1;
  std::function<bool()> stop_;
  bool truncated_ = false;
  std::int64_t video_packets_ = 0;
};

}  // namespace persona::io
