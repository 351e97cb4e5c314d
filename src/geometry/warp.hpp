// Grid warps as cv::remap maps (absolute positions) or displacements (relative ones).
#pragma once

#include <opencv2/core.hpp>

namespace persona {

/// x + d(x) at every pixel: the cv::remap map of a displacement field.
inline cv::Mat2f map_from_displacement(const cv::Mat2f& d) {
  cv::Mat2f m(d.size());
  for (int y = 0; y < d.rows; ++y)
    for (int x = 0; x < d.cols; ++x) m(y, x) = d(y, x) + cv::Vec2f(float(x), float(y));
  return m;
}

/// m(x) - x at every pixel: the displacement of a cv::remap map.
inline cv::Mat2f displacement_from_map(const cv::Mat2f& m) {
  cv::Mat2f d(m.size());
  for (int y = 0; y < m.rows; ++y)
    for (int x = 0; x < m.cols; ++x) d(y, x) = m(y, x) - cv::Vec2f(float(x), float(y));
  return d;
}

}  // namespace persona
