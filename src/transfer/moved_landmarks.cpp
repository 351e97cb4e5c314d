#include "transfer/moved_landmarks.hpp"

#include <algorithm>
#include <cassert>

namespace persona {

std::vector<cv::Point2f> moved_landmarks(const std::vector<cv::Point2f>& landmarks,
                                         const cv::Mat3f& displacement, const CanonicalGrid& grid) {
  assert(displacement.size() == grid.size());
  std::vector<cv::Point2f> out;
  out.reserve(landmarks.size());
  for (const cv::Point2f& f : landmarks) {
    const int u = std::clamp(cvRound(f.x), 0, grid.width - 1);
    const int v = std::clamp(cvRound(f.y), 0, grid.height - 1);
    const cv::Vec3f d = displacement(v, u);
    out.emplace_back(f.x + static_cast<float>(d[0] * grid.px_per_cm),
                     f.y - static_cast<float>(d[1] * grid.px_per_cm));
  }
  return out;
}

}  // namespace persona
