// An opened media input (file, URL or "-" for stdin): its streams and their packets in
// file order. The reading half shared by VideoReader and the streaming source.
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "io/media/libav.hpp"

namespace persona::io {

class Demuxer {
 public:
  /// Opens `url` and probes its streams. Throws std::runtime_error("URL: problem") when
  /// it cannot be opened, is not media, or has no video stream. While `stop` returns
  /// true, blocking reads give up and the input ends: a stopped run must not wait for a
  /// pipe that never delivers again. `timeout_s` > 0: an input that delivers no data for
  /// that long (a URL that does not answer, a pipe gone quiet) throws "URL: no data for
  /// N s". Stdin is read through poll() so that both reach a pipe too.
  explicit Demuxer(const std::string& url, std::function<bool()> stop = {}, double timeout_s = 0);
  ~Demuxer();
  Demuxer(const Demuxer&) = delete;
  Demuxer& operator=(const Demuxer&) = delete;

  /// The input's name in messages: the URL, or "stdin" for "-".
  const std::string& url() const { return url_; }
  AVFormatContext& context() const { return *ctx_; }
  /// The first video stream that is not a cover picture.
  const AVStream& video_stream() const { return *ctx_->streams[video_index_]; }

  /// The next packet of any stream. False at the end of the input or once stopped; a
  /// truncated file just ends there. Throws on a read error or a timeout, naming the URL.
  /// Where the format allows discontinuities (MPEG-TS) and a stream's timeline starts again
  /// (streams joined end to end), every later packet is moved to continue it.
  bool read(AVPacket* packet);
  /// True once read() ended at damage (a file cut short) rather than at a proper end.
  bool truncated() const { return truncated_; }

 private:
  struct AvioFree {
    void operator()(AVIOContext* c) const;
  };

  static int interrupt_callback(void* self);
  static int read_stdin(void* self, std::uint8_t* buffer, int size);
  /// Throws for `ret` < 0: the timeout's message once it expired, else libav's.
  void check(int ret, const char* what) const;
  void continue_timeline(AVPacket& packet);

  std::string url_;
  std::unique_ptr<AVIOContext, AvioFree> stdin_io_;  // "-" only
  AVFormatContext* ctx_ = nullptr;
  int video_index_ = -1;
  std::function<bool()> stop_;
  std::chrono::duration<double> timeout_;                // zero: none
  std::chrono::steady_clock::time_point waiting_since_;  // of the current open or read
  std::int64_t bytes_seen_ = 0;  // bytes read when waiting_since_ was last set
  bool timed_out_ = false;
  std::vector<std::int64_t> last_dts_;   // per stream, microseconds, after offset_us_
  std::vector<std::int64_t> last_step_;  // per stream, its last dts increase (microseconds)
  std::int64_t end_us_ = 0;              // the latest dts + duration of any stream
  std::int64_t offset_us_ = 0;           // added to every timestamp after a restart
  bool truncated_ = false;
  std::int64_t video_packets_ = 0;
};

}  // namespace persona::io
