// The glue every FFmpeg user in io/ shares: owning handles for libav objects and the
// conversion of libav error codes into std::runtime_error messages.
#pragma once

#include <memory>
#include <string>

extern "C" {
#include <libavcodec/avcodec.h>
#include <libavformat/avformat.h>
#include <libavutil/frame.h>
#include <libavutil/pixdesc.h>
#include <libswscale/swscale.h>
}

namespace persona::io {

struct AvFrameFree {
  void operator()(AVFrame* f) const { av_frame_free(&f); }
};
struct AvPacketFree {
  void operator()(AVPacket* p) const { av_packet_free(&p); }
};
struct AvCodecContextFree {
  void operator()(AVCodecContext* c) const { avcodec_free_context(&c); }
};
struct SwsContextFree {
  void operator()(SwsContext* s) const { sws_freeContext(s); }
};
using FramePtr = std::unique_ptr<AVFrame, AvFrameFree>;
using PacketPtr = std::unique_ptr<AVPacket, AvPacketFree>;
using CodecContextPtr = std::unique_ptr<AVCodecContext, AvCodecContextFree>;
using SwsPtr = std::unique_ptr<SwsContext, SwsContextFree>;

/// Allocations that cannot fail short of memory exhaustion (throw std::bad_alloc).
FramePtr make_frame();
PacketPtr make_packet();

/// libav's text for an AVERROR code.
std::string av_error_text(int err);

/// Throws std::runtime_error("WHERE: WHAT: libav's text") when `ret` < 0; returns `ret`.
int av_check(int ret, const std::string& where, const char* what);

/// libav's name for an URL: "-" is stdin or stdout, per `output`.
std::string av_url(const std::string& url, bool output);

}  // namespace persona::io
