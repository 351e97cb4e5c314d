// Grid warps as cv::remap maps (absolute positions) or displacements (relative ones).
#pragma once

#include <opencv2/core.hpp>

namespace persona {

/// d + sign (x, y) at every pixel x = (column, row), a row at a time as interleaved floats
/// (a loop that vectorises; Mat element access per pixel took 0.05 ms at the paper's grid).
inline cv::Mat2f add_position(const cv::Mat2f& d, float sign) {
  cv::Mat2f m(d.size());
  for (int y = 0; y < d.rows; ++y) {
    const float* in = d[y][0].val;
    float* out = m[y][0].val;
    const float fy = sign * float(y);
    for (int x = 0; x < d.cols; ++x) {
      out[2 * x] = in[2 * x] + sign * float(x);
      out[2 * x + 1] = in[2 * x + 1] + fy;
    }
  }
  return m;
}

/// x + d(x) at every pixel: the cv::remap map of a displacement field.
inline cv::Mat2f map_from_displacement(const cv::Mat2f& d) {
  return add_position(d, 1.f);
}

/// m(x) - x at every pixel: the displacement of a cv::remap map.
inline cv::Mat2f displacement_from_map(const cv::Mat2f& m) {
  return add_position(m, -1.f);
}

}  // namespace persona
