// Triangle scan conversion: vertices snapped to 1/256 pixel, integer edge functions and the
// top-left fill rule, so triangles sharing an edge cover each pixel centre exactly once. The
// orthographic depth rasterizer below and the perspective renderer (render/rasterizer.hpp)
// both use it.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

namespace persona {

/// A point in fixed-point pixel coordinates (1/256 pixel); pixel centres are at integers.
struct SnappedPoint {
  std::int32_t x = 0, y = 0;
};

/// Rasterizing beyond this many pixels from the origin could overflow the edge functions.
inline constexpr float kGuardBand = 1 << 20;
inline constexpr int kSubpixel = 256;

/// Rounds to the sub-pixel grid; the same input always gives the same point, which is what
/// makes shared edges watertight. Points must lie within the guard band.
inline SnappedPoint snap(cv::Point2f p) {
  const auto round = [](float v) {
    return static_cast<std::int32_t>(v * kSubpixel + (v >= 0 ? 0.5f : -0.5f));
  };
  return {round(p.x), round(p.y)};
}
inline bool in_guard_band(cv::Point2f p) {
  return std::abs(p.x) < kGuardBand && std::abs(p.y) < kGuardBand;
}

/// The pixels whose centres lie within `margin` (1/256 pixel) of the triangle's bounding box,
/// clipped to `clip`: empty for most sub-pixel triangles, which is the cheap early out.
inline cv::Rect pixel_bounds(SnappedPoint a, SnappedPoint b, SnappedPoint c, cv::Rect clip,
                             int margin = 0) {
  const std::int32_t x0 = std::min(a.x, std::min(b.x, c.x)) - margin;
  const std::int32_t x1 = std::max(a.x, std::max(b.x, c.x)) + margin;
  const std::int32_t y0 = std::min(a.y, std::min(b.y, c.y)) - margin;
  const std::int32_t y1 = std::max(a.y, std::max(b.y, c.y)) + margin;
  // Arithmetic shifts: floor division, also for negative coordinates.
  const int px0 = std::max(clip.x, (x0 + kSubpixel - 1) >> 8);
  const int px1 = std::min(clip.x + clip.width, (x1 >> 8) + 1);
  const int py0 = std::max(clip.y, (y0 + kSubpixel - 1) >> 8);
  const int py1 = std::min(clip.y + clip.height, (y1 >> 8) + 1);
  return px0 < px1 && py0 < py1 ? cv::Rect(px0, py0, px1 - px0, py1 - py0) : cv::Rect();
}

/// One triangle set up for scan conversion (either winding).
class ScreenTriangle {
 public:
  /// False for a triangle of zero area on the sub-pixel grid (it covers nothing).
  bool set(SnappedPoint a, SnappedPoint b, SnappedPoint c) {
    v_ = {a, b, c};
    area_ = edge(a, b, c);
    if (area_ == 0) return false;
    // Scan with positive area: a clockwise triangle's edges run the other way (the same
    // lines, so the same edge values negated), and edge i stays opposite the caller's vertex i.
    flipped_ = area_ < 0;
    const std::int64_t sign = flipped_ ? -1 : 1;
    area_ *= sign;
    for (int i = 0; i < 3; ++i) {
      const SnappedPoint p = v_[(i + 1) % 3], q = v_[(i + 2) % 3];
      dx_[i] = sign * (std::int64_t{q.x} - p.x);
      dy_[i] = sign * (std::int64_t{q.y} - p.y);
      // Top-left rule: with y down and positive area, top edges run +x and left edges -y;
      // a centre exactly on any other edge belongs to the neighbour across it.
      bias_[i] = (dy_[i] < 0 || (dy_[i] == 0 && dx_[i] > 0)) ? 0 : -1;
    }
    return true;
  }

  /// Twice the signed area in the caller's vertex order, pixels^2: negative when the vertices
  /// run counter-clockwise as seen on screen (y down).
  double signed_area() const {
    return (flipped_ ? -1.0 : 1.0) * static_cast<double>(area_) / (kSubpixel * kSubpixel);
  }

  /// Calls visit(x, y, w0, w1, w2) for every covered pixel centre in `r` (pixel_bounds of the
  /// vertices, clipped), with the screen-space barycentric weights of the vertices in the
  /// order given to set().
  template <class Visit>
  void for_each_pixel(cv::Rect r, Visit&& visit) const {
    if (r.empty()) return;
    std::int64_t row[3];
    for (int i = 0; i < 3; ++i)
      row[i] = at(i, std::int64_t{r.x} * kSubpixel, std::int64_t{r.y} * kSubpixel);
    const float inv_area = 1.f / static_cast<float>(area_);
    for (int y = r.y; y < r.br().y; ++y) {
      std::int64_t e0 = row[0], e1 = row[1], e2 = row[2];
      for (int x = r.x; x < r.br().x; ++x) {
        if (((e0 + bias_[0]) | (e1 + bias_[1]) | (e2 + bias_[2])) >= 0)
          visit(x, y, e0 * inv_area, e1 * inv_area, e2 * inv_area);
        e0 -= dy_[0] * kSubpixel, e1 -= dy_[1] * kSubpixel, e2 -= dy_[2] * kSubpixel;
      }
      for (int i = 0; i < 3; ++i) row[i] += dx_[i] * kSubpixel;
    }
  }

  /// Which of 16 sub-samples of pixel (x, y) the triangle covers. They form a rank-1 lattice
  /// (sample i at ((i + 0.5) / 16, ((7 i mod 16) + 0.5) / 16) in the pixel square), so
  /// every row and column of a 16 x 16 sub-grid holds one: near-horizontal and near-vertical
  /// edges get 16 coverage levels, not the 4 of a 4 x 4 grid.
  std::uint16_t sample_mask(int x, int y) const {
    std::int64_t e[3];
    for (int i = 0; i < 3; ++i)
      e[i] = at(i, std::int64_t{x} * kSubpixel, std::int64_t{y} * kSubpixel);
    std::uint16_t mask = 0;
    for (int s = 0; s < 16; ++s) {
      const int ox = 16 * s - kSampleReach, oy = 16 * (7 * s % 16) - kSampleReach;
      bool in = true;
      for (int i = 0; i < 3; ++i) in &= e[i] + dx_[i] * oy - dy_[i] * ox + bias_[i] >= 0;
      mask |= static_cast<std::uint16_t>(in) << s;
    }
    return mask;
  }

  /// Sub-sample offsets reach this far from a pixel centre, in 1/256 pixel.
  static constexpr int kSampleReach = 120;

 private:
  friend class SampleMasks;
  static std::int64_t edge(SnappedPoint p, SnappedPoint q, SnappedPoint s) {
    return (std::int64_t{q.x} - p.x) * (std::int64_t{s.y} - p.y) -
           (std::int64_t{q.y} - p.y) * (std::int64_t{s.x} - p.x);
  }
  // Edge function of edge i (opposite vertex i) at a fixed-point position.
  std::int64_t at(int i, std::int64_t x, std::int64_t y) const {
    const SnappedPoint p = v_[(i + 1) % 3];
    return dx_[i] * (y - p.y) - dy_[i] * (x - p.x);
  }

  std::array<SnappedPoint, 3> v_;
  std::int64_t area_ = 0, dx_[3] = {}, dy_[3] = {}, bias_[3] = {};
  bool flipped_ = false;
};

/// ScreenTriangle::sample_mask for many pixels of one triangle, the same masks: each edge's
/// 16 sub-sample offsets computed once, the tests in 32-bit lanes (four at a time, with the
/// GCC/Clang vector extension). That is exact while the triangle spans less than 2^21
/// sub-pixels (8192 px) per axis: the offsets stay below 2^29 in magnitude, and an edge value
/// beyond that decides every sample alone. Larger triangles take the 64-bit path.
class SampleMasks {
 public:
  explicit SampleMasks(const ScreenTriangle& t) : t_(t) {
    narrow_ = true;
    for (int i = 0; i < 3; ++i) narrow_ &= std::max(std::abs(t.dx_[i]), std::abs(t.dy_[i])) < kWide;
    if (!narrow_) return;
    for (int i = 0; i < 3; ++i)
      for (int s = 0; s < 16; ++s) {
        const int ox = 16 * s - ScreenTriangle::kSampleReach,
                  oy = 16 * (7 * s % 16) - ScreenTriangle::kSampleReach;
        offset_[i][s / 4][s % 4] = static_cast<std::int32_t>(t.dx_[i] * oy - t.dy_[i] * ox);
      }
  }

  std::uint16_t operator()(int x, int y) const {
    if (!narrow_) return t_.sample_mask(x, y);
    Lanes covered = {0, 0, 0, 0};
    std::int32_t e[3];
    for (int i = 0; i < 3; ++i)
      e[i] = static_cast<std::int32_t>(std::clamp<std::int64_t>(
          t_.at(i, std::int64_t{x} * kSubpixel, std::int64_t{y} * kSubpixel) + t_.bias_[i],
          -kDecides, kDecides));
    for (int q = 0; q < 4; ++q) {
      // A sample is in when all three edge values are >= 0: their OR has no sign bit.
      const Lanes v = (e[0] + offset_[0][q]) | (e[1] + offset_[1][q]) | (e[2] + offset_[2][q]);
      const Lanes bits = {1 << (4 * q), 2 << (4 * q), 4 << (4 * q), 8 << (4 * q)};
      covered |= (v >= 0) & bits;
    }
    return static_cast<std::uint16_t>(covered[0] | covered[1] | covered[2] | covered[3]);
  }

 private:
  using Lanes = std::int32_t __attribute__((vector_size(16)));
  static constexpr std::int64_t kWide = std::int64_t{1} << 21, kDecides = std::int64_t{1} << 29;
  const ScreenTriangle& t_;
  bool narrow_;
  Lanes offset_[3][4];  // [edge][sample / 4], lane sample % 4
};

/// Rasterizes triangles whose vertices are given as (column, row, depth) into `depth`,
/// keeping the largest depth per pixel (nearest to a viewer at +z). Pixels no triangle
/// covers keep their value; pixel centres are at integer coordinates.
void rasterize_depth(const std::vector<cv::Point3f>& vertices,
                     const std::vector<cv::Vec3i>& triangles, cv::Mat1f& depth);

}  // namespace persona
