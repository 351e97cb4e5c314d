#include "transfer/roughness.hpp"

#include <cassert>
#include <limits>

#include "geometry/bilinear.hpp"

namespace persona {

double laplacian_energy(const cv::Mat3f& field, const cv::Mat1b& mask) {
  assert(field.size() == mask.size());
  double sum = 0;
  long n = 0;
  for (int y = 1; y + 1 < field.rows; ++y) {
    const cv::Vec3f *up = field[y - 1], *row = field[y], *down = field[y + 1];
    const uchar *mu = mask[y - 1], *m = mask[y], *md = mask[y + 1];
    for (int x = 1; x + 1 < field.cols; ++x) {
      if (!(m[x] && m[x - 1] && m[x + 1] && mu[x] && md[x])) continue;
      const cv::Vec3f l = up[x] + down[x] + row[x - 1] + row[x + 1] - 4 * row[x];
      sum += l.dot(l);
      ++n;
    }
  }
  return n > 0 ? sum / n : std::numeric_limits<double>::quiet_NaN();
}

double shape_roughness(const cv::Mat3f& displacement, const cv::Mat1f& depth,
                       const CanonicalGrid& grid, const cv::Mat1b& mask) {
  assert(displacement.size() == depth.size());
  const float px = static_cast<float>(grid.px_per_cm);
  cv::Mat3f shape(displacement.size());
  for (int y = 0; y < shape.rows; ++y)
    for (int x = 0; x < shape.cols; ++x) {
      const cv::Vec3f d = displacement(y, x);
      // Model +y is grid -v.
      const cv::Point2f to(x + d[0] * px, y - d[1] * px);
      shape(y, x) = {d[0], d[1], depth(y, x) + d[2] - bilinear(depth, to)};
    }
  return laplacian_energy(shape, mask);
}

}  // namespace persona
