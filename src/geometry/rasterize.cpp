#include "geometry/rasterize.hpp"

#include <algorithm>
#include <cmath>

namespace persona {

void rasterize_depth(const std::vector<cv::Point3f>& v, const std::vector<cv::Vec3i>& triangles,
                     cv::Mat1f& depth) {
  for (const auto& t : triangles) {
    const cv::Point3f a = v[t[0]], b = v[t[1]], c = v[t[2]];
    const float area = (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x);
    if (std::abs(area) < 1e-12f) continue;
    const int x0 = std::max(0, static_cast<int>(std::ceil(std::min({a.x, b.x, c.x}))));
    const int x1 = std::min(depth.cols - 1, static_cast<int>(std::floor(std::max({a.x, b.x, c.x}))));
    const int y0 = std::max(0, static_cast<int>(std::ceil(std::min({a.y, b.y, c.y}))));
    const int y1 = std::min(depth.rows - 1, static_cast<int>(std::floor(std::max({a.y, b.y, c.y}))));
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x) {
        // Barycentric coordinates; a small tolerance closes cracks on shared edges.
        const float w0 = ((b.x - x) * (c.y - y) - (b.y - y) * (c.x - x)) / area;
        const float w1 = ((c.x - x) * (a.y - y) - (c.y - y) * (a.x - x)) / area;
        const float w2 = 1.f - w0 - w1;
        constexpr float eps = -1e-5f;
        if (w0 < eps || w1 < eps || w2 < eps) continue;
        const float z = w0 * a.z + w1 * b.z + w2 * c.z;
        float& d = depth(y, x);
        if (z > d) d = z;
      }
  }
}

}  // namespace persona
