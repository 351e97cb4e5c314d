#include "transfer/roughness.hpp"

#include <cassert>
#include <limits>

#include "geometry/bilinear.hpp"

namespace persona {

double laplacian_energy(const cv::Mat3f& field, const cv::Mat1b& mask, int components) {
  assert(field.size() == mask.size() && components >= 1 && components <= 3);
  double sum = 0;
  long n = 0;
  for (int y = 1; y + 1 < field.rows; ++y) {
    const cv::Vec3f *up = field[y - 1], *row = field[y], *down = field[y + 1];
    const uchar *mu = mask[y - 1], *m = mask[y], *md = mask[y + 1];
    for (int x = 1; x + 1 < field.cols; ++x) {
      if (!(m[x] && m[x - 1] && m[x + 1] && mu[x] && md[x])) continue;
      const cv::Vec3f l = up[x] + down[x] + row[x - 1] + row[x + 1] - 4 * row[x];
      for (int c = 0; c < components; ++c) sum += l[c] * l[c];
      ++n;
    }
  }
  return n > 0 ? sum / n : std::numeric_limits<double>::quiet_NaN();
}

double shape_roughness(const cv::Mat3f& displacement, const cv::Mat1f& depth,
                       const CanonicalGrid& grid, const cv::Mat1b& mask, cv::Mat3f& shape) {
  assert(displacement.size() == depth.size() && depth.isContinuous());
  const float px = static_cast<float>(grid.px_per_cm);
  const cv::Size size = depth.size();
  const float* z = depth[0];
  // Only the mask's pixels enter the energy's stencils.
  shape.create(size);
  for (int y = 0; y < size.height; ++y) {
    const cv::Vec3f* d = displacement[y];
    const uchar* m = mask[y];
    cv::Vec3f* out = shape[y];
    for (int x = 0; x < size.width; ++x) {
      if (!m[x]) continue;
      // Model +y is grid -v.
      const BilinearTap t = bilinear_tap(size, size.width, {x + d[x][0] * px, y - d[x][1] * px});
      out[x] = {d[x][0], d[x][1], z[y * size.width + x] + d[x][2] - bilinear(z, t)};
    }
  }
  return laplacian_energy(shape, mask);
}

}  // namespace persona
