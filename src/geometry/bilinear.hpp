// Bilinear lookup in an image of values (depths, maps, point grids), positions clamped to the
// image so a lookup at or beyond the border repeats the border.
#pragma once

#include <algorithm>

#include <opencv2/core.hpp>

namespace persona {

template <class T>
T bilinear(const cv::Mat_<T>& m, cv::Point2f p) {
  const float x = std::clamp(p.x, 0.f, m.cols - 1.001f);
  const float y = std::clamp(p.y, 0.f, m.rows - 1.001f);
  const int x0 = static_cast<int>(x), y0 = static_cast<int>(y);
  const float fx = x - x0, fy = y - y0;
  return (1 - fy) * ((1 - fx) * m(y0, x0) + fx * m(y0, x0 + 1)) +
         fy * ((1 - fx) * m(y0 + 1, x0) + fx * m(y0 + 1, x0 + 1));
}

}  // namespace persona
