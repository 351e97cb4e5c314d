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
    for (int u = 0; u < W; ++u) {
      const cv::Vec3f p = s.points(v, u), du = s.du(v, u), dv = s.dv(v, u);
      const float a = du.dot(du), b = du.dot(dv), c = dv.dot(dv), det = a * c - b * b;
      // A degenerate frame (never on a depth map, whose tangents carry the grid's x and y)
      // takes no step.
      const float inv = std::abs(det) > 1e-12f ? 1 / det : 0.f;
      const cv::Vec3f su = (c * du - b * dv) * inv, sv = (a * dv - b * du) * inv;
      s.frames[v * W + u] = {{p[0], p[1], p[2]}, {su[0], su[1], su[2]}, {sv[0], sv[1], sv[2]}};
    }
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

// Three floats as the packed lookups read them from a cv::Mat3f.
struct Float3 {
  float v[3];
};
inline const Float3* float3s(const cv::Mat3f& m) {
  assert(m.isContinuous());
  return reinterpret_cast<const Float3*>(m.ptr<float>());
}

inline float dot3(const float* a, const float* b) {
  return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

// v rotated by the rotation taking the direction of a onto that of b (Rodrigues, without the
// matrix); opposite normals have no meaningful frame and leave v as it is.
inline void rotate_between(const float* a, const float* b, float* v) {
  const float na = 1 / std::sqrt(dot3(a, a)), nb = 1 / std::sqrt(dot3(b, b));
  const float ua[3] = {a[0] * na, a[1] * na, a[2] * na}, ub[3] = {b[0] * nb, b[1] * nb, b[2] * nb};
  const float c = dot3(ua, ub);
  if (c < -0.999f) return;
  const float k[3] = {ua[1] * ub[2] - ua[2] * ub[1], ua[2] * ub[0] - ua[0] * ub[2],
                      ua[0] * ub[1] - ua[1] * ub[0]};
  const float kv[3] = {k[1] * v[2] - k[2] * v[1], k[2] * v[0] - k[0] * v[2],
                       k[0] * v[1] - k[1] * v[0]};
  const float s = 1 / (1 + c);
  v[0] += kv[0] + (k[1] * kv[2] - k[2] * kv[1]) * s;
  v[1] += kv[1] + (k[2] * kv[0] - k[0] * kv[2]) * s;
  v[2] += kv[2] + (k[0] * kv[1] - k[1] * kv[0]) * s;
}

// Gauss-Newton on the tangential part of q - M(s, t) from p: the foot point of q on the
// surface, its tap and the offset q - M there; m is left at the frame of the last step.
inline BilinearTap foot_point(const GridSurface& s, const float* q, cv::Point2f& p, float* offset,
                              SurfaceFrame& m) {
  const cv::Size size = s.points.size();
  const SurfaceFrame* frames = s.frames.data();
  for (int it = 0;; ++it) {
    m = bilinear_packed(frames, bilinear_tap(size, size.width, p));
    const float r[3] = {q[0] - m.point[0], q[1] - m.point[1], q[2] - m.point[2]};
    float su = dot3(m.step_u, r), sv = dot3(m.step_v, r);
    const float n = std::sqrt(su * su + sv * sv);
    if (n < kLinearStepPx || it == 7) {
      // Small enough for the surface to be its tangent plane over the step: take it without
      // another Gauss-Newton round (what is left is ~ step^2 x curvature, below 0.01 px on a
      // face); the offset is read at the new position, so q = M(p) + offset stays exact.
      p += cv::Point2f(su, sv);
      const BilinearTap t = bilinear_tap(size, size.width, p);
      const Float3 at = bilinear_packed(float3s(s.points), t);
      for (int c = 0; c < 3; ++c) offset[c] = q[c] - at.v[c];
      return t;
    }
    // A step of a few pixels at most: the motion of a face between frames is local.
    if (n > 3.f) su *= 3.f / n, sv *= 3.f / n;
    p += cv::Point2f(su, sv);
  }
}

}  // namespace

SurfacePoint locate_on_surface(const GridSurface& s, const cv::Vec3f& q, cv::Point2f p,
                               BilinearTap* tap) {
  SurfacePoint out;
  const float qf[3] = {q[0], q[1], q[2]};
  SurfaceFrame m;
  const BilinearTap t = foot_point(s, qf, p, out.offset.val, m);
  if (tap) *tap = t;
  out.position = p;
  return out;
}

DeformationTransfer::DeformationTransfer(GridSurface driver, GridSurface puppet,
                                         GridCorrespondence c, TransferParams params)
    : driver_(std::move(driver)), puppet_(std::move(puppet)), corr_(std::move(c)), params_(params) {
  const cv::Size size = puppet_.points.size();
  raw_ = cv::Mat1f::zeros(size);
  direction_ = cv::Mat3f::zeros(size);
  displacement_ = cv::Mat3f::zeros(size);
  const cv::Size dsize = driver_.points.size();
  at_foot_.resize(dsize.area());
  for (int v = 0; v < dsize.height; ++v)
    for (int u = 0; u < dsize.width; ++u) {
      const cv::Point2f f(corr_.driver_to_puppet(v, u));
      const cv::Vec3f pp = bilinear(puppet_.points, f), pn = bilinear(puppet_.normals, f);
      const cv::Vec3f n = driver_.normals(v, u);
      at_foot_[v * dsize.width + u] = {
          {pp[0], pp[1], pp[2]}, {pn[0], pn[1], pn[2]}, {n[0], n[1], n[2]}};
    }
  for (int v = 0; v < size.height; ++v)
    for (int u = 0; u < size.width; ++u) {
      if (!puppet_.mask(v, u)) continue;
      pixels_.push_back(v * size.width + u);
      taps_.push_back(bilinear_tap(dsize, dsize.width, cv::Point2f(corr_.puppet_to_driver(v, u))));
      driver_at_.push_back(bilinear(driver_.points[0], taps_.back()));
    }
  tracks_.assign(pixels_.size(), FootTrack{});
}

// The raw magnitudes f of puppet mask pixels [begin, end), the loop of a frame. (Dispatched
// to AVX2 it runs no faster: its lookups are gathers of a few floats each.)
void DeformationTransfer::magnitudes(const cv::Mat3f& delta, int begin, int end) {
  const float to_px = static_cast<float>(params_.px_per_cm);
  const Float3* D = float3s(delta);
  const cv::Vec3f* P = puppet_.points[0];
  float* raw = raw_[0];
  cv::Vec3f* dir_out = direction_[0];
  for (int k = begin; k < end; ++k) {
    const int i = pixels_[k];
    FootTrack& track = tracks_[k];
    const Float3 d = bilinear_packed(D, taps_[k]);
    const float len = std::sqrt(dot3(d.v, d.v));
    if (len < 1e-6f) {
      raw[i] = 0;
      dir_out[i] = {0, 0, 0};
      track.tracked = false;
      continue;
    }
    const cv::Vec3f& x = driver_at_[k];
    const float q[3] = {x[0] + d.v[0], x[1] + d.v[1], x[2] + d.v[2]};
    // From the last frame's foot point moved by the last frame's tangent frame along q's
    // motion since (its first Gauss-Newton step without a lookup): GN then mostly stops at
    // its first sample. Without a last frame, from the driver position itself.
    const BilinearTap& t = taps_[k];
    cv::Point2f foot(float(t.offset % t.stride) + t.fx, float(t.offset / t.stride) + t.fy);
    if (track.tracked) {
      const float dq[3] = {q[0] - track.q[0], q[1] - track.q[1], q[2] - track.q[2]};
      foot = track.foot + cv::Point2f(dot3(track.frame.step_u, dq), dot3(track.frame.step_v, dq));
    }
    float offset[3];
    const AtFoot at =
        bilinear_packed(at_foot_.data(), foot_point(driver_, q, foot, offset, track.frame));
    track.tracked = true;
    track.foot = foot;
    std::copy(q, q + 3, track.q);
    // What is left of q off the driver's surface goes along in the puppet's local frame.
    rotate_between(at.driver_normal, at.puppet_normal, offset);
    const float inv = 1 / len;
    const cv::Vec3f dir(d.v[0] * inv, d.v[1] * inv, d.v[2] * inv);
    dir_out[i] = dir;
    // In grid pixels, the units of the paper's mesh and of its ROF parameters.
    const cv::Vec3f& p = P[i];
    raw[i] = (dir[0] * (at.puppet_point[0] + offset[0] - p[0]) +
              dir[1] * (at.puppet_point[1] + offset[1] - p[1]) +
              dir[2] * (at.puppet_point[2] + offset[2] - p[2])) *
             to_px;
  }
}

const cv::Mat3f& DeformationTransfer::process(const cv::Mat3f& delta) {
  assert(delta.size() == driver_.points.size() && delta.isContinuous());
  cv::parallel_for_(cv::Range(0, static_cast<int>(pixels_.size())),
                    [&](const cv::Range& r) { magnitudes(delta, r.start, r.end); });
  const float to_px = static_cast<float>(params_.px_per_cm);
  const cv::Mat1f& f = rof_huber(raw_, puppet_.mask, params_.rof, rof_);
  const float* fs = f[0];
  const cv::Vec3f* dir = direction_[0];
  cv::Vec3f* out = displacement_[0];
  for (int i : pixels_) out[i] = dir[i] * (fs[i] / to_px);
  raw_ /= to_px;
  return displacement_;
}

}  // namespace persona
