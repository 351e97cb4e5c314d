#include "io/media/picture_convert.hpp"

#include <cassert>
#include <stdexcept>

#include <opencv2/core.hpp>

namespace persona::io {
namespace {

// Same-size colour conversion: bilinear chroma is what players do, and exact enough
// that a BGR round trip stays far above 40 dB PSNR.
constexpr int kSwsFlags = SWS_BILINEAR;

// swscale only knows the YUV matrices it has coefficients for; it maps the rest to BT.601.
void set_colorspace(SwsContext* sws, AVColorSpace space, bool yuv_full_range, bool yuv_is_src) {
  const int* coeffs = sws_getCoefficients(space);
  const int yuv_range = yuv_full_range ? 1 : 0;
  if (yuv_is_src)
    sws_setColorspaceDetails(sws, coeffs, yuv_range, coeffs, 1, 0, 1 << 16, 1 << 16);
  else
    sws_setColorspaceDetails(sws, coeffs, 1, coeffs, yuv_range, 0, 1 << 16, 1 << 16);
}

// swscale's vector code may store a few bytes past the end of the last row it writes (a
// width whose rows are not a multiple of its vector size): BGR images get spare bytes
// beyond their last row, outside the image's view.
constexpr std::size_t kRowSlack = 64;

bool has_slack(const cv::Mat& m, cv::Size size) {
  return m.type() == CV_8UC3 && m.size() == size && m.isContinuous() && m.u &&
         m.data + m.total() * m.elemSize() + kRowSlack <= m.u->origdata + m.u->size;
}

void create_with_slack(cv::Mat& m, cv::Size size) {
  if (has_slack(m, size)) return;
  const int spare_rows = 1 + static_cast<int>(kRowSlack) / (3 * size.width);
  m = cv::Mat(size.height + spare_rows, size.width, CV_8UC3).rowRange(0, size.height);
}

bool full_range(AVPixelFormat f, AVColorRange r) {
  return r == AVCOL_RANGE_JPEG || f == AV_PIX_FMT_YUVJ420P || f == AV_PIX_FMT_YUVJ422P ||
         f == AV_PIX_FMT_YUVJ444P;
}

}  // namespace

BgrFromFrame::BgrFromFrame(int rotation_deg, cv::Size coded_size)
    : rotation_deg_(rotation_deg), coded_size_(coded_size) {
  assert(rotation_deg % 90 == 0 && rotation_deg >= 0 && rotation_deg < 360);
}

void BgrFromFrame::convert(const AVFrame& frame, cv::Mat& bgr) {
  const cv::Size size = coded_size_.empty() ? cv::Size(frame.width, frame.height) : coded_size_;
  if (!sws_ || frame.width != width_ || frame.height != height_ || frame.format != format_) {
    const auto format = static_cast<AVPixelFormat>(frame.format);
    sws_.reset(sws_getContext(frame.width, frame.height, format, size.width, size.height,
                              AV_PIX_FMT_BGR24, kSwsFlags, nullptr, nullptr, nullptr));
    if (!sws_)
      throw std::runtime_error(std::string("cannot convert pixel format ") +
                               av_get_pix_fmt_name(format) + " to BGR");
    set_colorspace(sws_.get(), frame.colorspace, full_range(format, frame.color_range), true);
    width_ = frame.width;
    height_ = frame.height;
    format_ = frame.format;
  }
  cv::Mat& target = rotation_deg_ == 0 ? bgr : unrotated_;
  create_with_slack(target, size);
  uint8_t* dst[4] = {target.data, nullptr, nullptr, nullptr};
  int dst_stride[4] = {static_cast<int>(target.step), 0, 0, 0};
  sws_scale(sws_.get(), frame.data, frame.linesize, 0, frame.height, dst, dst_stride);
  switch (rotation_deg_) {
    case 90:
      cv::rotate(unrotated_, bgr, cv::ROTATE_90_CLOCKWISE);
      break;
    case 180:
      cv::rotate(unrotated_, bgr, cv::ROTATE_180);
      break;
    case 270:
      cv::rotate(unrotated_, bgr, cv::ROTATE_90_COUNTERCLOCKWISE);
      break;
    default:
      break;
  }
}

FrameFromBgr::FrameFromBgr(int width, int height, AVPixelFormat format, AVColorSpace space,
                           AVColorRange range)
    : width_(width), height_(height), format_(format), space_(space), range_(range) {
  sws_.reset(sws_getContext(width, height, AV_PIX_FMT_BGR24, width, height, format, kSwsFlags,
                            nullptr, nullptr, nullptr));
  if (!sws_)
    throw std::runtime_error(std::string("cannot convert BGR to pixel format ") +
                             av_get_pix_fmt_name(format));
  set_colorspace(sws_.get(), space, full_range(format, range), false);
}

void FrameFromBgr::convert(const cv::Mat& bgr, AVFrame& frame) {
  assert(bgr.type() == CV_8UC3 && bgr.cols == width_ && bgr.rows == height_);
  av_frame_unref(&frame);
  frame.width = width_;
  frame.height = height_;
  frame.format = format_;
  frame.colorspace = space_;
  frame.color_range = range_;
  av_check(av_frame_get_buffer(&frame, 0), "encoder", "cannot allocate a frame");
  const uint8_t* src[4] = {bgr.data, nullptr, nullptr, nullptr};
  const int src_stride[4] = {static_cast<int>(bgr.step), 0, 0, 0};
  sws_scale(sws_.get(), src, src_stride, 0, height_, frame.data, frame.linesize);
}

}  // namespace persona::io
