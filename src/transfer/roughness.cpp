#include "transfer/roughness.hpp"

#include <cassert>
#include <limits>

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

}  // namespace persona
