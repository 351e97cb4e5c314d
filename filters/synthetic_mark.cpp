#include "filters/synthetic_mark.hpp"

#include <algorithm>

#include <opencv2/imgproc.hpp>

namespace persona {

FrameFormat SyntheticMarkStage::configure(const FrameFormat& input) {
  // About 1/40 of the frame height, legible from 240p to 4K.
  scale_ = std::max(0.35, input.height / 1000.0);
  thickness_ = std::max(1, input.height / 500);
  return input;
}

void SyntheticMarkStage::process(FrameRecord& frame) {
  cv::Mat& img = frame.image;
  int base = 0;
  const cv::Size t = cv::getTextSize(text_, cv::FONT_HERSHEY_SIMPLEX, scale_, thickness_, &base);
  const int pad = std::max(3, t.height / 2);
  const cv::Rect box = cv::Rect(img.cols - t.width - 3 * pad, img.rows - t.height - base - 3 * pad,
                                t.width + 2 * pad, t.height + base + 2 * pad) &
                       cv::Rect(0, 0, img.cols, img.rows);
  if (box.empty()) return;
  // The stage may share the frame's pixels with the source: draw on a copy.
  img = img.clone();
  cv::Mat roi = img(box);
  roi = roi * 0.4;  // darken behind the text so it reads on any background
  cv::putText(img, text_, {box.x + pad, box.y + pad + t.height}, cv::FONT_HERSHEY_SIMPLEX, scale_,
              {255, 255, 255}, thickness_, cv::LINE_AA);
}

}  // namespace persona
