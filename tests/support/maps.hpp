// Properties of 2-D maps (absolute grid positions, as cv::remap reads them) for tests.
#pragma once

#include <opencv2/core.hpp>

namespace persona::test {

/// The Jacobian determinant of a map at an interior pixel (central differences): 1 for the
/// identity, below 1 where it squeezes, at or below 0 where it folds.
inline double jacobian_determinant(const cv::Mat2f& map, int x, int y) {
  const cv::Vec2f du = (map(y, x + 1) - map(y, x - 1)) / 2,
                  dv = (map(y + 1, x) - map(y - 1, x)) / 2;
  return double(du[0]) * dv[1] - double(du[1]) * dv[0];
}

}  // namespace persona::test
