#include "io/media/video_reader.hpp"

#include "io/media/demuxer.hpp"
#include "io/media/picture_convert.hpp"
#include "io/media/video_decoder.hpp"

namespace persona::io {

struct VideoReader::Impl {
  explicit Impl(const std::string& url)
      : demuxer(url),
        info(video_info(demuxer.context(), demuxer.video_stream())),
        decoder(demuxer.video_stream(), url),
        to_bgr(info.rotation_deg) {}

  // Pulls packets until the decoder yields a frame; false once it is drained.
  bool next_frame() {
    const int video_index = demuxer.video_stream().index;
    while (!decoder.receive(frame.get())) {
      if (drained) return false;
      if (!demuxer.read(packet.get())) {
        decoder.send(nullptr);
        drained = true;
        continue;
      }
      if (packet->stream_index == video_index) decoder.send(packet.get());
      av_packet_unref(packet.get());
    }
    return true;
  }

  Demuxer demuxer;
  VideoInfo info;
  VideoDecoder decoder;
  BgrFromFrame to_bgr;
  PacketPtr packet = make_packet();
  FramePtr frame = make_frame();
  bool drained = false;
};

VideoReader::VideoReader(const std::string& url) : impl_(std::make_unique<Impl>(url)) {}
VideoReader::~VideoReader() = default;

const VideoInfo& VideoReader::info() const {
  return impl_->info;
}

bool VideoReader::read(cv::Mat& bgr, double* pts_seconds) {
  if (!impl_->next_frame()) return false;
  const AVFrame& f = *impl_->frame;
  impl_->to_bgr.convert(f, bgr);
  if (pts_seconds) {
    const AVStream& s = impl_->demuxer.video_stream();
    const std::int64_t start = s.start_time == AV_NOPTS_VALUE ? 0 : s.start_time;
    *pts_seconds = f.best_effort_timestamp == AV_NOPTS_VALUE
                       ? 0.0
                       : static_cast<double>(f.best_effort_timestamp - start) * av_q2d(s.time_base);
  }
  av_frame_unref(impl_->frame.get());
  return true;
}

}  // namespace persona::io
