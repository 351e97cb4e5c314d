#include "io/media/libav.hpp"

#include <new>
#include <stdexcept>

namespace persona::io {

FramePtr make_frame() {
  FramePtr f(av_frame_alloc());
  if (!f) throw std::bad_alloc();
  return f;
}

PacketPtr make_packet() {
  PacketPtr p(av_packet_alloc());
  if (!p) throw std::bad_alloc();
  return p;
}

std::string av_error_text(int err) {
  char buf[AV_ERROR_MAX_STRING_SIZE] = {};
  av_strerror(err, buf, sizeof buf);
  return buf;
}

int av_check(int ret, const std::string& where, const char* what) {
  if (ret < 0) throw std::runtime_error(where + ": " + what + ": " + av_error_text(ret));
  return ret;
}

std::string av_url(const std::string& url, bool output) {
  if (url == "-") return output ? "pipe:1" : "pipe:0";
  return url;
}

}  // namespace persona::io
