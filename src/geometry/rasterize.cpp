#include "geometry/rasterize.hpp"

namespace persona {

void rasterize_depth(const std::vector<cv::Point3f>& v, const std::vector<cv::Vec3i>& triangles,
                     cv::Mat1f& depth) {
  const cv::Rect image(0, 0, depth.cols, depth.rows);
  ScreenTriangle tri;
  for (const auto& t : triangles) {
    const cv::Point3f a = v[t[0]], b = v[t[1]], c = v[t[2]];
    if (!in_guard_band({a.x, a.y}) || !in_guard_band({b.x, b.y}) || !in_guard_band({c.x, c.y}))
      continue;
    const SnappedPoint sa = snap({a.x, a.y}), sb = snap({b.x, b.y}), sc = snap({c.x, c.y});
    const cv::Rect r = pixel_bounds(sa, sb, sc, image);
    if (r.empty() || !tri.set(sa, sb, sc)) continue;
    tri.for_each_pixel(r, [&](int x, int y, float w0, float w1, float w2) {
      const float z = w0 * a.z + w1 * b.z + w2 * c.z;
      float& d = depth(y, x);
      if (z > d) d = z;
    });
  }
}

}  // namespace persona
