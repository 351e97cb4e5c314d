#include "transfer/deformation_transfer.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <limits>

#include <opencv2/core/utility.hpp>

#include "geometry/bilinear.hpp"
#include "geometry/warp.hpp"

namespace persona {
TransferParams TransferParams::from_config(const Config& cfg, const CanonicalGrid& grid) {
  TransferParams p;
  p.rof.weight = cfg.real("transfer.rof_weight", 0.0, 1e3);
  p.rof.epsilon = cfg.real("transfer.rof_epsilon", 1e-6, 1e3);
  p.rof.iterations = static_cast<int>(cfg.integer("transfer.rof_iterations", 0, 10000));
  p.rof.tolerance = cfg.real("transfer.rof_tolerance", 0.0, 1.0);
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
  s.frames.resize(depth.total());
  for (int v = 0; v < H; ++v)
    for (int u = 0; u < W; ++u) s.frames[v * W + u] = {s.points(v, u), s.du(v, u), s.dv(v, u)};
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

namespace {

// A Gauss-Newton step shorter than this (grid px) is taken on the tangent plane, without
// sampling the surface again.
constexpr float kLinearStepPx = 0.25f;

// The GN step at the tap's sample: the tangential part of r in the (du, dv) frame.
inline cv::Vec2f tangential_step(const SurfaceFrame& m, const cv::Vec3f& r, bool& ok) {
  const float a = m.du.dot(m.du), b = m.du.dot(m.dv), c = m.dv.dot(m.dv);
  const float det = a * c - b * b;
  ok = std::abs(det) > 1e-12f;
  const float rs = m.du.dot(r), rt = m.dv.dot(r);
  return ok ? cv::Vec2f((c * rs - b * rt) / det, (a * rt - b * rs) / det) : cv::Vec2f(0, 0);
}

inline cv::Vec3f unit(const cv::Vec3f& v) {
  return v * (1 / std::sqrt(v.dot(v)));
}

// v rotated by the rotation taking unit a onto unit b (Rodrigues, without the matrix);
// opposite normals have no meaningful frame and leave v as it is.
inline cv::Vec3f rotate_between(const cv::Vec3f& a, const cv::Vec3f& b, const cv::Vec3f& v) {
  const float c = a.dot(b);
  if (c < -0.999f) return v;
  const cv::Vec3f k = a.cross(b);
  const cv::Vec3f kv = k.cross(v);
  return v + kv + k.cross(kv) * (1 / (1 + c));
}

}  // namespace

SurfacePoint locate_on_surface(const GridSurface& s, const cv::Vec3f& q, cv::Point2f p,
                               BilinearTap* tap) {
  // Gauss-Newton on the tangential part of q - M(s, t): the foot point of q on the surface.
  const cv::Size size = s.points.size();
  const SurfaceFrame* data = s.frames.data();
  cv::Vec3f r;
  for (int it = 0; it < 8; ++it) {
    const SurfaceFrame m = bilinear(data, bilinear_tap(size, size.width, p));
    r = q - m.point;
    bool ok;
    cv::Vec2f step = tangential_step(m, r, ok);
    if (!ok) break;
    const float n = std::sqrt(step.dot(step));
    if (n < kLinearStepPx || it == 7) {
      // Small enough for the surface to be its tangent plane over the step: take it without
      // another Gauss-Newton round (what is left is ~ step^2 x curvature, below 0.01 px on a
      // face); the offset is read at the new position, so q = M(p) + offset stays exact.
      p += cv::Point2f(step[0], step[1]);
      const BilinearTap t = bilinear_tap(size, size.width, p);
      if (tap) *tap = t;
      return {p, q - bilinear(s.points[0], t)};
    }
    // A step of a few pixels at most: the motion of a face between frames is local.
    if (n > 3.f) step *= 3.f / n;
    p += cv::Point2f(step[0], step[1]);
  }
  if (tap) *tap = bilinear_tap(size, size.width, p);
  return {p, r};
}

DeformationTransfer::DeformationTransfer(GridSurface driver, GridSurface puppet,
                                         GridCorrespondence c, TransferParams params)
    : driver_(std::move(driver)), puppet_(std::move(puppet)), corr_(std::move(c)), params_(params) {
  const cv::Size size = puppet_.points.size();
  raw_ = cv::Mat1f::zeros(size);
  direction_ = cv::Mat3f::zeros(size);
  displacement_ = cv::Mat3f::zeros(size);
  foot_ = cv::Mat2f(size, cv::Vec2f::all(std::numeric_limits<float>::quiet_NaN()));
  const cv::Size dsize = driver_.points.size();
  at_foot_.resize(dsize.area());
  for (int v = 0; v < dsize.height; ++v)
    for (int u = 0; u < dsize.width; ++u) {
      const cv::Vec2f f = corr_.driver_to_puppet(v, u);
      const cv::Vec3f n = driver_.normals(v, u);
      at_foot_[v * dsize.width + u] = {f[0], f[1], n[0], n[1], n[2]};
    }
  puppet_pn_.resize(size.area());
  for (int v = 0; v < size.height; ++v)
    for (int u = 0; u < size.width; ++u) {
      const cv::Vec3f p = puppet_.points(v, u), n = puppet_.normals(v, u);
      puppet_pn_[v * size.width + u] = {p[0], p[1], p[2], n[0], n[1], n[2]};
    }
  for (int v = 0; v < size.height; ++v)
    for (int u = 0; u < size.width; ++u) {
      if (!puppet_.mask(v, u)) continue;
      pixels_.push_back(v * size.width + u);
      taps_.push_back(bilinear_tap(dsize, dsize.width, cv::Point2f(corr_.puppet_to_driver(v, u))));
      driver_at_.push_back(bilinear(driver_.points[0], taps_.back()));
    }
}

const cv::Mat3f& DeformationTransfer::process(const cv::Mat3f& delta) {
  assert(delta.size() == driver_.points.size() && delta.isContinuous());
  const float to_px = static_cast<float>(params_.px_per_cm);
  const cv::Vec3f* D = delta[0];
  const cv::Vec3f* P = puppet_.points[0];
  const cv::Size psize = puppet_.points.size();
  float* raw = raw_[0];
  cv::Vec3f* dir_out = direction_[0];
  cv::Vec2f* feet = foot_[0];
  cv::parallel_for_(cv::Range(0, static_cast<int>(pixels_.size())), [&](const cv::Range& r) {
    for (int k = r.start; k < r.end; ++k) {
      const int i = pixels_[k];
      raw[i] = 0;
      dir_out[i] = {0, 0, 0};
      const cv::Vec3f d = bilinear(D, taps_[k]);
      const float len = std::sqrt(d.dot(d));
      if (len < 1e-6f) {
        feet[i] = cv::Vec2f::all(std::numeric_limits<float>::quiet_NaN());
        continue;
      }
      const cv::Vec3f q = driver_at_[k] + d;
      // From the last frame's foot point: the face moves little between frames, so GN
      // usually stops at its first sample there.
      const BilinearTap& x = taps_[k];
      const cv::Point2f start =
          std::isnan(feet[i][0])
              ? cv::Point2f(float(x.offset % x.stride) + x.fx, float(x.offset / x.stride) + x.fy)
              : cv::Point2f(feet[i]);
      BilinearTap foot_tap;
      const SurfacePoint foot = locate_on_surface(driver_, q, start, &foot_tap);
      feet[i] = foot.position;
      // At the foot point: its puppet position F and the driver's normal, packed.
      const cv::Vec<float, 5> fn = bilinear(at_foot_.data(), foot_tap);
      const cv::Point2f st(fn[0], fn[1]);
      const cv::Vec6f pn = bilinear(puppet_pn_.data(), bilinear_tap(psize, psize.width, st));
      // What is left of q off the driver's surface goes along in the puppet's local frame.
      const cv::Vec3f target = cv::Vec3f(pn[0], pn[1], pn[2]) +
                               rotate_between(unit(cv::Vec3f(fn[2], fn[3], fn[4])),
                                              unit(cv::Vec3f(pn[3], pn[4], pn[5])), foot.offset);
      const cv::Vec3f dir = d * (1 / len);
      dir_out[i] = dir;
      // In grid pixels, the units of the paper's mesh and of its ROF parameters.
      raw[i] = dir.dot(target - P[i]) * to_px;
    }
  });
  const cv::Mat1f& f = rof_huber(raw_, puppet_.mask, params_.rof, rof_);
  const float* fs = f[0];
  cv::Vec3f* out = displacement_[0];
  for (int i : pixels_) out[i] = dir_out[i] * (fs[i] / to_px);
  raw_ /= to_px;
  return displacement_;
}

}  // namespace persona
