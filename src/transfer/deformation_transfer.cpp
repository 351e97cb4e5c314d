#include "transfer/deformation_transfer.hpp"

#include <algorithm>
#include <cmath>

#include <opencv2/core/utility.hpp>

#include "geometry/bilinear.hpp"
#include "geometry/warp.hpp"

namespace persona {
TransferParams TransferParams::from_config(const Config& cfg, const CanonicalGrid& grid) {
  TransferParams p;
  p.rof.weight = cfg.real("transfer.rof_weight", 0.0, 1e3);
  p.rof.epsilon = cfg.real("transfer.rof_epsilon", 1e-6, 1e3);
  p.rof.iterations = static_cast<int>(cfg.integer("transfer.rof_iterations", 0, 10000));
  p.px_per_cm = grid.px_per_cm;
  return p;
}

GridSurface grid_surface(const cv::Mat1f& depth, const cv::Mat1b& mask, const CanonicalGrid& grid) {
  GridSurface s;
  s.points.create(depth.size());
  for (int v = 0; v < depth.rows; ++v)
    for (int u = 0; u < depth.cols; ++u) {
      const cv::Point3f p = grid.point(static_cast<float>(u), static_cast<float>(v), depth(v, u));
      s.points(v, u) = {p.x, p.y, p.z};
    }
  s.normals = shape_normals(depth, grid);
  s.du.create(depth.size());
  s.dv.create(depth.size());
  const int W = depth.cols, H = depth.rows;
  for (int v = 0; v < H; ++v)
    for (int u = 0; u < W; ++u) {
      const int u0 = std::max(u - 1, 0), u1 = std::min(u + 1, W - 1);
      const int v0 = std::max(v - 1, 0), v1 = std::min(v + 1, H - 1);
      s.du(v, u) = (s.points(v, u1) - s.points(v, u0)) / float(u1 - u0);
      s.dv(v, u) = (s.points(v1, u) - s.points(v0, u)) / float(v1 - v0);
    }
  s.mask = mask.clone();
  return s;
}

GridCorrespondence GridCorrespondence::identity(cv::Size size) {
  GridCorrespondence c;
  c.driver_to_puppet = map_from_displacement(cv::Mat2f::zeros(size));
  c.puppet_to_driver = c.driver_to_puppet.clone();
  return c;
}

cv::Vec3f surface_normal(const GridSurface& s, cv::Point2f p) {
  return cv::normalize(bilinear(s.normals, p));
}

SurfacePoint locate_on_surface(const GridSurface& s, const cv::Vec3f& q, cv::Point2f p) {
  // Gauss-Newton on the tangential part of q - M(s, t): the foot point of q on the surface.
  for (int it = 0; it < 8; ++it) {
    const cv::Vec3f ms = bilinear(s.du, p), mt = bilinear(s.dv, p);
    const cv::Vec3f r = q - bilinear(s.points, p);
    const float a = ms.dot(ms), b = ms.dot(mt), c = mt.dot(mt);
    const float det = a * c - b * b;
    if (!(std::abs(det) > 1e-12f)) break;
    const float rs = ms.dot(r), rt = mt.dot(r);
    cv::Vec2f step((c * rs - b * rt) / det, (a * rt - b * rs) / det);
    // A step of a few pixels at most: the motion of a face between frames is local.
    const float n = std::sqrt(step.dot(step));
    if (n > 3.f) step *= 3.f / n;
    p += cv::Point2f(step[0], step[1]);
    if (n < 1e-3f) break;
  }
  return {p, q - bilinear(s.points, p)};
}

cv::Matx33f rotation_between(const cv::Vec3f& a, const cv::Vec3f& b) {
  const cv::Vec3f v = a.cross(b);
  const float c = a.dot(b);
  if (c < -0.999f) return cv::Matx33f::eye();  // opposite normals: no meaningful frame
  const cv::Matx33f K(0, -v[2], v[1], v[2], 0, -v[0], -v[1], v[0], 0);
  return cv::Matx33f::eye() + K + K * K * (1 / (1 + c));
}

DeformationTransfer::DeformationTransfer(GridSurface driver, GridSurface puppet,
                                         GridCorrespondence c, TransferParams params)
    : driver_(std::move(driver)), puppet_(std::move(puppet)), corr_(std::move(c)), params_(params) {
  raw_ = cv::Mat1f::zeros(puppet_.points.size());
  direction_ = cv::Mat3f::zeros(puppet_.points.size());
  displacement_ = cv::Mat3f::zeros(puppet_.points.size());
}

const cv::Mat3f& DeformationTransfer::process(const cv::Mat3f& delta) {
  const int W = puppet_.points.cols, H = puppet_.points.rows;
  const float to_px = static_cast<float>(params_.px_per_cm);
  cv::parallel_for_(cv::Range(0, H), [&](const cv::Range& rows) {
    for (int v = rows.start; v < rows.end; ++v)
      for (int u = 0; u < W; ++u) {
        raw_(v, u) = 0;
        direction_(v, u) = {0, 0, 0};
        if (!puppet_.mask(v, u)) continue;
        const cv::Point2f x(corr_.puppet_to_driver(v, u));
        const cv::Vec3f d = bilinear(delta, x);
        const float len = static_cast<float>(cv::norm(d));
        if (len < 1e-6f) continue;
        const cv::Vec3f q = bilinear(driver_.points, x) + d;
        const SurfacePoint foot = locate_on_surface(driver_, q, x);
        const cv::Point2f st = bilinear(corr_.driver_to_puppet, foot.position);
        // What is left of q off the driver's surface goes along in the puppet's local frame.
        const cv::Matx33f R =
            rotation_between(surface_normal(driver_, foot.position), surface_normal(puppet_, st));
        const cv::Vec3f target = bilinear(puppet_.points, st) + R * foot.offset;
        const cv::Vec3f dir = d / len;
        direction_(v, u) = dir;
        // In grid pixels, the units of the paper's mesh and of its ROF parameters.
        raw_(v, u) = dir.dot(target - puppet_.points(v, u)) * to_px;
      }
  });
  const cv::Mat1f& f = rof_huber(raw_, puppet_.mask, params_.rof, rof_);
  for (int v = 0; v < H; ++v)
    for (int u = 0; u < W; ++u) displacement_(v, u) = direction_(v, u) * (f(v, u) / to_px);
  raw_ /= to_px;
  return displacement_;
}

}  // namespace persona
