#include "face/lip_mask.hpp"

#include <cassert>

#include <opencv2/imgproc.hpp>

namespace persona {

cv::Mat1b outer_lip_mask(const std::vector<cv::Point2f>& landmarks68, cv::Size size, int grow_px) {
  assert(landmarks68.size() == 68 && grow_px >= 0);
  std::vector<cv::Point> lips;
  for (int i = 48; i <= 59; ++i)
    lips.emplace_back(cvRound(landmarks68[i].x), cvRound(landmarks68[i].y));
  cv::Mat1b m(size, uchar(0));
  // Not convex: the upper lip's bow dips between its peaks.
  cv::fillPoly(m, std::vector<std::vector<cv::Point>>{lips}, 255);
  if (grow_px > 0)
    cv::dilate(m, m,
               cv::getStructuringElement(cv::MORPH_ELLIPSE, {2 * grow_px + 1, 2 * grow_px + 1}));
  return m;
}

}  // namespace persona
