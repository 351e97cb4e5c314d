#include "render/vertex_normals.hpp"

#include <cmath>

namespace persona {

std::vector<cv::Point3f> vertex_normals(const std::vector<cv::Point3f>& vertices,
                                        const std::vector<cv::Vec3i>& triangles) {
  std::vector<cv::Vec3f> sum(vertices.size(), cv::Vec3f(0, 0, 0));
  for (const auto& t : triangles) {
    const cv::Vec3f a(vertices[t[0]]), b(vertices[t[1]]), c(vertices[t[2]]);
    // The cross product's length is twice the area: that is the weighting.
    const cv::Vec3f n = (b - a).cross(c - a);
    for (int k = 0; k < 3; ++k) sum[t[k]] += n;
  }
  std::vector<cv::Point3f> out(vertices.size());
  for (size_t i = 0; i < sum.size(); ++i) {
    const float len = std::sqrt(sum[i].dot(sum[i]));
    out[i] = len > 0 ? cv::Point3f(sum[i] / len) : cv::Point3f(0, 0, 1);
  }
  return out;
}

}  // namespace persona
