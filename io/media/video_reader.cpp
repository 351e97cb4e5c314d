#include "io/media/video_reader.hpp"

#include "io/media/media_input.hpp"

namespace persona::io {

struct VideoReader::Impl {
  explicit Impl(const std::string& url) : input(url) {}
  MediaInput input;
  DecodedFrame frame;
};

VideoReader::VideoReader(const std::string& url) : impl_(std::make_unique<Impl>(url)) {}
VideoReader::~VideoReader() = default;

const VideoInfo& VideoReader::info() const {
  return impl_->input.info();
}

bool VideoReader::read(cv::Mat& bgr, double* pts_seconds) {
  DecodedFrame& f = impl_->frame;
  if (!impl_->input.read(f)) return false;
  bgr = f.bgr;
  // The frame's buffer now belongs to the caller; the next read decodes into a new one.
  f.bgr = cv::Mat();
  if (pts_seconds) {
    const AVStream& s = impl_->input.video_stream();
    const std::int64_t start = s.start_time == AV_NOPTS_VALUE ? 0 : s.start_time;
    *pts_seconds = static_cast<double>(f.pts - start) * av_q2d(s.time_base);
  }
  return true;
}

}  // namespace persona::io
