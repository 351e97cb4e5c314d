#include "io/media/media_writer.hpp"

#include <cstdio>
#include <filesystem>
#include <mutex>
#include <optional>
#include <stdexcept>

extern "C" {
#include <libavutil/opt.h>
}

#include "io/atomic_file.hpp"
#include "io/media/audio_transcoder.hpp"
#include "io/media/picture_convert.hpp"

namespace persona::io {
namespace {

// A plain path gets a temporary name and a rename; pipes, URLs and existing files that are
// not regular (a device such as /dev/full, a named pipe) are written directly.
bool is_plain_file(const std::string& url) {
  if (url == "-" || url.find("://") != std::string::npos || url.rfind("pipe:", 0) == 0)
    return false;
  std::error_code ec;
  const auto status = std::filesystem::status(url, ec);
  return !std::filesystem::exists(status) || std::filesystem::is_regular_file(status);
}

const AVOutputFormat* choose_format(const std::string& url, const std::string& format) {
  std::string name = format == "y4m" ? "yuv4mpegpipe" : format;
  if (name.empty() && url == "-") name = "matroska";
  const AVOutputFormat* f = av_guess_format(name.empty() ? nullptr : name.c_str(),
                                            name.empty() ? url.c_str() : nullptr, nullptr);
  if (!f)
    throw std::runtime_error(url + ": " +
                             (name.empty() ? "no container for this file name extension (use -f)"
                                           : "unknown output format '" + name + "'"));
  return f;
}

// The container's own codec for raw formats (y4m, rawvideo); the configured one where the
// container holds it; else the container's default (webm: VP9).
const AVCodec* choose_encoder(const AVOutputFormat& f, const EncodeSettings& s,
                              const std::string& url) {
  const bool raw =
      f.video_codec == AV_CODEC_ID_RAWVIDEO || f.video_codec == AV_CODEC_ID_WRAPPED_AVFRAME;
  const AVCodec* c =
      raw ? avcodec_find_encoder(f.video_codec) : avcodec_find_encoder_by_name(s.codec.c_str());
  if (!raw && !c) throw std::runtime_error("no video encoder named '" + s.codec + "'");
  if (c && avformat_query_codec(&f, c->id, FF_COMPLIANCE_NORMAL) != 1)
    c = avcodec_find_encoder(f.video_codec);
  if (!c) throw std::runtime_error(url + ": no video encoder for the " + f.name + " container");
  return c;
}

bool supports(const AVCodec& c, AVPixelFormat p) {
  if (!c.pix_fmts) return true;
  for (const AVPixelFormat* q = c.pix_fmts; *q != AV_PIX_FMT_NONE; ++q)
    if (*q == p) return true;
  return false;
}

// 4:2:0 where the size allows it (what players expect), 4:4:4 for odd sizes (4:2:0 needs
// even ones), the configured format for raw output.
AVPixelFormat choose_pixel_format(const AVCodec& c, const OutputVideo& v, const EncodeSettings& s) {
  if (c.id == AV_CODEC_ID_RAWVIDEO) {
    const AVPixelFormat p = av_get_pix_fmt(s.raw_pixel_format.c_str());
    if (p == AV_PIX_FMT_NONE)
      throw std::runtime_error("unknown raw pixel format '" + s.raw_pixel_format + "'");
    return p;
  }
  const bool even = v.width % 2 == 0 && v.height % 2 == 0;
  for (AVPixelFormat p : {even ? AV_PIX_FMT_YUV420P : AV_PIX_FMT_YUV444P, AV_PIX_FMT_YUV444P})
    if (supports(c, p)) return p;
  return c.pix_fmts[0];
}

}  // namespace

struct MediaWriter::Impl {
  std::string url;
  std::optional<AtomicFile> file;  // plain files only: pipes and URLs are written directly
  std::int64_t video_frames = 0;   // given to write_video
  AVFormatContext* oc = nullptr;
  CodecContextPtr enc;
  AVStream* video_out = nullptr;
  struct Audio {
    const AVStream* in;
    AVStream* out;
    std::unique_ptr<AudioTranscoder> transcoder;  // null: packets are copied
  };
  std::vector<Audio> audio;
  std::unique_ptr<FrameFromBgr> from_bgr;
  FramePtr frame = make_frame();
  PacketPtr packet = make_packet();
  std::mutex mux_mutex;

  ~Impl() {
    if (!oc) return;
    if (!(oc->oformat->flags & AVFMT_NOFILE)) avio_closep(&oc->pb);
    avformat_free_context(oc);
  }

  // Sends `f` (nullptr: end) and muxes every packet the encoder hands back.
  void encode(const AVFrame* f) {
    av_check(avcodec_send_frame(enc.get(), f), url, "cannot encode video");
    for (;;) {
      const int ret = avcodec_receive_packet(enc.get(), packet.get());
      if (ret == AVERROR(EAGAIN) || ret == AVERROR_EOF) return;
      av_check(ret, url, "cannot encode video");
      av_packet_rescale_ts(packet.get(), enc->time_base, video_out->time_base);
      packet->stream_index = video_out->index;
      std::lock_guard lock(mux_mutex);
      av_check(av_interleaved_write_frame(oc, packet.get()), url, "cannot write video");
    }
  }

  // Muxes an audio packet given in `time_base` (the caller's packet is left alone).
  void mux_audio(const AVPacket& p, AVRational time_base, const AVStream& out) {
    PacketPtr copy = make_packet();
    av_check(av_packet_ref(copy.get(), &p), url, "audio packet");
    av_packet_rescale_ts(copy.get(), time_base, out.time_base);
    copy->stream_index = out.index;
    copy->pos = -1;
    std::lock_guard lock(mux_mutex);
    av_check(av_interleaved_write_frame(oc, copy.get()), url, "cannot write audio");
  }
};

MediaWriter::MediaWriter(const std::string& url, const std::string& format,
                         const EncodeSettings& settings, const OutputVideo& video,
                         const std::vector<const AVStream*>& audio)
    : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  m.url = url == "-" ? "stdout" : url;  // the name in messages
  if (is_plain_file(url)) m.file.emplace(url);
  const std::string write_path = m.file ? m.file->temp_path().string() : url;
  const AVOutputFormat* ofmt = choose_format(url, format);
  av_check(avformat_alloc_output_context2(&m.oc, ofmt, nullptr, nullptr), url,
           "cannot create the output");

  const AVCodec* codec = choose_encoder(*ofmt, settings, url);
  m.enc.reset(avcodec_alloc_context3(codec));
  if (!m.enc) throw std::bad_alloc();
  m.enc->width = video.width;
  m.enc->height = video.height;
  m.enc->pix_fmt = choose_pixel_format(*codec, video, settings);
  m.enc->time_base = video.time_base;
  m.enc->framerate = video.frame_rate;
  m.enc->colorspace = video.color_space;
  m.enc->color_range = video.color_range;
  m.enc->thread_count = settings.threads;
  if (ofmt->flags & AVFMT_GLOBALHEADER) m.enc->flags |= AV_CODEC_FLAG_GLOBAL_HEADER;
  AVDictionary* opts = nullptr;
  if (codec->id == AV_CODEC_ID_H264) {
    av_dict_set(&opts, "preset", settings.preset.c_str(), 0);
    av_dict_set_int(&opts, "crf", settings.crf, 0);
    if (!settings.tune.empty()) av_dict_set(&opts, "tune", settings.tune.c_str(), 0);
  }
  const int opened = avcodec_open2(m.enc.get(), codec, &opts);
  av_dict_free(&opts);
  av_check(opened, url, "cannot open the video encoder");
  m.from_bgr = std::make_unique<FrameFromBgr>(video.width, video.height, m.enc->pix_fmt,
                                              video.color_space, video.color_range);

  m.video_out = avformat_new_stream(m.oc, nullptr);
  if (!m.video_out) throw std::bad_alloc();
  m.video_out->time_base = m.enc->time_base;
  m.video_out->avg_frame_rate = video.frame_rate;
  av_check(avcodec_parameters_from_context(m.video_out->codecpar, m.enc.get()), url,
           "video stream parameters");

  for (const AVStream* in : audio) {
    // y4m and raw video carry no audio at all: nothing worth a warning.
    if (ofmt->audio_codec == AV_CODEC_ID_NONE) continue;
    const AVCodecID id = in->codecpar->codec_id;
    const bool copy = avformat_query_codec(ofmt, id, FF_COMPLIANCE_NORMAL) == 1;
    // Else the container's own audio codec (webm: Opus through libopus where it is built in).
    const AVCodec* encoder = copy ? nullptr : avcodec_find_encoder(ofmt->audio_codec);
    if (!copy && !encoder) {
      std::fprintf(stderr, "persona: %s: the %s container cannot hold %s audio; dropped\n",
                   url.c_str(), ofmt->name, avcodec_get_name(id));
      continue;
    }
    AVStream* out = avformat_new_stream(m.oc, nullptr);
    if (!out) throw std::bad_alloc();
    av_dict_copy(&out->metadata, in->metadata, 0);
    if (copy) {
      av_check(avcodec_parameters_copy(out->codecpar, in->codecpar), url, "audio stream");
      out->codecpar->codec_tag = 0;
      out->time_base = in->time_base;
      m.audio.push_back({in, out, nullptr});
      continue;
    }
    auto transcoder = std::make_unique<AudioTranscoder>(
        *in, *encoder, (ofmt->flags & AVFMT_GLOBALHEADER) != 0, url);
    av_check(avcodec_parameters_from_context(out->codecpar, &transcoder->encoder()), url,
             "audio stream");
    out->time_base = transcoder->encoder().time_base;
    std::fprintf(stderr, "persona: %s: the %s container cannot hold %s audio; re-encoded as %s\n",
                 url.c_str(), ofmt->name, avcodec_get_name(id), encoder->name);
    m.audio.push_back({in, out, std::move(transcoder)});
  }

  av_dict_set(&m.oc->metadata, "comment", "Synthetic media made by persona", 0);
  av_dict_set(&m.oc->metadata, "synthetic", "persona", 0);
  if (!(ofmt->flags & AVFMT_NOFILE))
    av_check(avio_open(&m.oc->pb, av_url(write_path, true).c_str(), AVIO_FLAG_WRITE), url,
             "cannot open for writing");
  AVDictionary* mux_opts = nullptr;
  // mp4/mov keep tags outside their fixed set only with use_metadata_tags.
  av_dict_set(&mux_opts, "movflags", "+use_metadata_tags", 0);
  const int written = avformat_write_header(m.oc, &mux_opts);
  av_dict_free(&mux_opts);
  av_check(written, url, "cannot write the header");
}

MediaWriter::~MediaWriter() = default;

void MediaWriter::write_video(const cv::Mat& bgr, std::int64_t pts) {
  Impl& m = *impl_;
  m.from_bgr->convert(bgr, *m.frame);
  m.frame->pts = pts;
  m.encode(m.frame.get());
  ++m.video_frames;
}

void MediaWriter::write_audio(const AVPacket& packet) {
  Impl& m = *impl_;
  for (Impl::Audio& a : m.audio) {
    if (a.in->index != packet.stream_index) continue;
    if (!a.transcoder) return m.mux_audio(packet, a.in->time_base, *a.out);
    // Called from one thread at a time (the reader's), so the transcoder needs no lock.
    a.transcoder->transcode(
        &packet, [&](AVPacket& p) { m.mux_audio(p, a.transcoder->encoder().time_base, *a.out); });
    return;
  }
}

bool MediaWriter::finish() {
  Impl& m = *impl_;
  if (m.file && m.video_frames == 0) return false;  // the temporary goes with the writer
  m.encode(nullptr);
  for (Impl::Audio& a : m.audio)
    if (a.transcoder)
      a.transcoder->transcode(
          nullptr, [&](AVPacket& p) { m.mux_audio(p, a.transcoder->encoder().time_base, *a.out); });
  {
    std::lock_guard lock(m.mux_mutex);
    av_check(av_write_trailer(m.oc), m.url, "cannot finish the file");
  }
  if (!(m.oc->oformat->flags & AVFMT_NOFILE)) avio_closep(&m.oc->pb);
  if (m.file) m.file->commit();
  return true;
}

std::string MediaWriter::description() const {
  const Impl& m = *impl_;
  return std::string(m.oc->oformat->name) + " / " + m.enc->codec->name + " " +
         av_get_pix_fmt_name(m.enc->pix_fmt);
}

}  // namespace persona::io
