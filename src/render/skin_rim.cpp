#include "render/skin_rim.hpp"

#include <algorithm>

#include <opencv2/imgproc.hpp>

namespace persona {

const cv::Mat1f& SkinRim::keep(const cv::Mat1f& coverage, const cv::Mat1f& skin, float width) {
  CV_Assert(coverage.size() == skin.size() && width > 0);
  const cv::Mat1b inside = coverage >= 1;
  cv::distanceTransform(inside, depth_, cv::DIST_L2, 3);
  keep_.create(coverage.size());
  for (int y = 0; y < keep_.rows; ++y)
    for (int x = 0; x < keep_.cols; ++x)
      keep_(y, x) =
          std::max(std::clamp((depth_(y, x) - width) / (0.5f * width), 0.f, 1.f), skin(y, x));
  // What is not wholly kept, and the outside: flooded from the box's border (the coverage's
  // box, so its border is outside but where the frame cuts the face), what the flood does not
  // reach is enclosed by kept skin.
  constexpr uchar kLeft = 255, kReached = 128;
  left_.create(keep_.size());
  for (int y = 0; y < keep_.rows; ++y)
    for (int x = 0; x < keep_.cols; ++x)
      left_(y, x) = keep_(y, x) < 0.99f || !inside(y, x) ? kLeft : 0;
  const auto flood = [&](int x, int y) {
    if (left_(y, x) == kLeft) cv::floodFill(left_, cv::Point(x, y), kReached, nullptr, 0, 0, 4);
  };
  for (int x = 0; x < left_.cols; ++x) flood(x, 0), flood(x, left_.rows - 1);
  for (int y = 0; y < left_.rows; ++y) flood(0, y), flood(left_.cols - 1, y);
  keep_.setTo(1.f, left_ == kLeft);
  return keep_;
}

}  // namespace persona
