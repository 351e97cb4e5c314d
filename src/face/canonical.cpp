#include "face/canonical.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include <opencv2/imgproc.hpp>

#include "geometry/bilinear.hpp"
#include "geometry/rasterize.hpp"

namespace persona {

CanonicalGrid CanonicalGrid::from_config(const Config& cfg, const FaceTemplate& t) {
  CanonicalGrid g;
  g.width = static_cast<int>(cfg.integer("canonical.width", 64, 1024));
  g.height = static_cast<int>(cfg.integer("canonical.height", 64, 1024));
  g.px_per_cm = cfg.real("canonical.px_per_cm", 1.0, 100.0);
  float ymin = std::numeric_limits<float>::max(), ymax = -ymin;
  float xmin = ymin, xmax = -ymin;
  for (const auto& v : t.vertices) {
    ymin = std::min(ymin, v.y), ymax = std::max(ymax, v.y);
    xmin = std::min(xmin, v.x), xmax = std::max(xmax, v.x);
  }
  if ((xmax - xmin) * g.px_per_cm > g.width || (ymax - ymin) * g.px_per_cm > g.height)
    throw std::runtime_error("config: canonical.px_per_cm = " + std::to_string(g.px_per_cm) +
                             " does not fit the template face on a " + std::to_string(g.width) +
                             "x" + std::to_string(g.height) + " grid");
  g.origin_u = (g.width - 1) / 2.0 - (xmin + xmax) / 2.0 * g.px_per_cm;
  g.origin_v = (g.height - 1) / 2.0 + (ymin + ymax) / 2.0 * g.px_per_cm;
  return g;
}

FaceShape template_shape(const FaceTemplate& t, const CanonicalGrid& grid) {
  std::vector<cv::Point3f> pts;
  pts.reserve(t.vertices.size());
  for (const auto& v : t.vertices) {
    const auto p = grid.to_grid(v);
    pts.emplace_back(p.x, p.y, v.z);
  }
  constexpr float kEmpty = -1e9f;
  FaceShape s;
  s.depth = cv::Mat1f(grid.size(), kEmpty);
  rasterize_depth(pts, t.triangles, s.depth);
  s.mask = s.depth > kEmpty / 2;
  // Close one-pixel cracks, then extend the depth outwards from the boundary.
  cv::Mat1b inside = s.mask.clone();
  cv::Mat1f dist;
  cv::Mat1i labels;
  cv::distanceTransform(~inside, dist, labels, cv::DIST_L2, cv::DIST_MASK_PRECISE,
                        cv::DIST_LABEL_PIXEL);
  std::vector<float> by_label(grid.width * grid.height + 1, 0.f);
  for (int y = 0; y < grid.height; ++y)
    for (int x = 0; x < grid.width; ++x)
      if (inside(y, x)) by_label[labels(y, x)] = s.depth(y, x);
  for (int y = 0; y < grid.height; ++y)
    for (int x = 0; x < grid.width; ++x)
      if (!inside(y, x)) s.depth(y, x) = by_label[labels(y, x)];
  return s;
}

std::vector<cv::Point2f> template_landmarks(const FaceTemplate& t, const CanonicalGrid& grid) {
  std::vector<cv::Point2f> out;
  for (int i = 0; i < kLandmarks; ++i)
    out.push_back(grid.to_grid(t.vertices[t.landmark_vertex[i]]));
  return out;
}

cv::Mat3f shape_normals(const cv::Mat1f& depth, const CanonicalGrid& grid) {
  cv::Mat1f dzdu, dzdv;
  // Central differences; z is in cm, the grid step is 1/px_per_cm cm, v grows downwards.
  cv::Sobel(depth, dzdu, CV_32F, 1, 0, 1, 0.5 * grid.px_per_cm, 0, cv::BORDER_REPLICATE);
  cv::Sobel(depth, dzdv, CV_32F, 0, 1, 1, 0.5 * grid.px_per_cm, 0, cv::BORDER_REPLICATE);
  cv::Mat3f n(depth.size());
  for (int y = 0; y < depth.rows; ++y)
    for (int x = 0; x < depth.cols; ++x) {
      // z = f(X, Y) with X = u / s and Y = -v / s: the normal is (-dz/dX, -dz/dY, 1).
      const float gx = dzdu(y, x), gy = -dzdv(y, x);
      const float inv = 1.f / std::sqrt(gx * gx + gy * gy + 1.f);
      n(y, x) = {-gx * inv, -gy * inv, inv};
    }
  return n;
}

cv::Mat3f grid_points(const cv::Mat1f& depth, const CanonicalGrid& grid) {
  cv::Mat3f points(depth.size());
  for (int v = 0; v < depth.rows; ++v)
    for (int u = 0; u < depth.cols; ++u) {
      const cv::Point3f p = grid.point(static_cast<float>(u), static_cast<float>(v), depth(v, u));
      points(v, u) = {p.x, p.y, p.z};
    }
  return points;
}

float sample_depth(const cv::Mat1f& depth, cv::Point2f p) {
  return bilinear(depth, p);
}

std::vector<cv::Point3f> lift(const std::vector<cv::Point2f>& grid_points, const cv::Mat1f& depth,
                              const CanonicalGrid& grid) {
  std::vector<cv::Point3f> out;
  out.reserve(grid_points.size());
  for (const auto& p : grid_points) out.push_back(grid.point(p.x, p.y, sample_depth(depth, p)));
  return out;
}

}  // namespace persona
