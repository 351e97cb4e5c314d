#include "face/grid_mesh.hpp"

#include <algorithm>
#include <cassert>

namespace persona {

GridMesh grid_mesh(const cv::Mat1f& depth, const cv::Mat1b& mask, const CanonicalGrid& grid,
                   int step) {
  assert(step >= 1);
  GridMesh m;
  m.vertex_index = cv::Mat1i(mask.size(), -1);
  for (int v = 0; v < mask.rows; v += step)
    for (int u = 0; u < mask.cols; u += step)
      if (mask(v, u)) {
        m.vertex_index(v, u) = static_cast<int>(m.vertices.size());
        m.vertices.push_back(grid.point(static_cast<float>(u), static_cast<float>(v), depth(v, u)));
        m.grid_uv.emplace_back(static_cast<float>(u), static_cast<float>(v));
      }
  // Rows grow downwards and y upwards, so (a, c, b) is counter-clockwise seen from +z.
  for (int v = 0; v + step < mask.rows; v += step)
    for (int u = 0; u + step < mask.cols; u += step) {
      const int a = m.vertex_index(v, u), b = m.vertex_index(v, u + step);
      const int c = m.vertex_index(v + step, u), d = m.vertex_index(v + step, u + step);
      if (a >= 0 && c >= 0 && d >= 0) m.triangles.emplace_back(a, c, d);
      if (a >= 0 && d >= 0 && b >= 0) m.triangles.emplace_back(a, d, b);
    }
  return m;
}

cv::Mat1b shade_depth(const cv::Mat1f& depth, const cv::Mat1b& mask, const CanonicalGrid& grid) {
  const cv::Mat3f n = shape_normals(depth, grid);
  const cv::Vec3f light = cv::normalize(cv::Vec3f(-0.4f, 0.5f, 1.f));
  cv::Mat1b out(depth.size(), 0);
  for (int y = 0; y < depth.rows; ++y)
    for (int x = 0; x < depth.cols; ++x)
      if (mask(y, x))
        out(y, x) = cv::saturate_cast<uchar>(30 + 225 * std::max(0.f, n(y, x).dot(light)));
  return out;
}

}  // namespace persona
