#include "transfer/deformation_transfer.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <cstddef>
#include <limits>
#include <stdexcept>

#include <opencv2/core/utility.hpp>

#include "geometry/bilinear.hpp"
#include "geometry/warp.hpp"
#include "math/simd_dispatch.hpp"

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
  s.points = grid_points(depth, grid);
  s.normals = shape_normals(depth, grid);
  s.mask = mask.clone();
  // Per pixel the point and the rows of (J^T J)^-1 J^T for the tangents J = [du dv] (central
  // differences, one-sided at the border).
  const int W = depth.cols, H = depth.rows;
  s.frames.resize(depth.total());
  for (int v = 0; v < H; ++v)
    for (int u = 0; u < W; ++u) {
      const int u0 = std::max(u - 1, 0), u1 = std::min(u + 1, W - 1);
      const int v0 = std::max(v - 1, 0), v1 = std::min(v + 1, H - 1);
      const cv::Vec3f p = s.points(v, u);
      const cv::Vec3f du = (s.points(v, u1) - s.points(v, u0)) / float(u1 - u0);
      const cv::Vec3f dv = (s.points(v1, u) - s.points(v0, u)) / float(v1 - v0);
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
      const SurfaceFrame at = bilinear_packed(frames, t);
      for (int c = 0; c < 3; ++c) offset[c] = q[c] - at.point[c];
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
      const BilinearTap t =
          bilinear_tap(dsize, dsize.width, cv::Point2f(corr_.puppet_to_driver(v, u)));
      driver_pos_[0].push_back(float(t.offset % t.stride) + t.fx);
      driver_pos_[1].push_back(float(t.offset / t.stride) + t.fy);
      const cv::Vec3f x = bilinear(driver_.points[0], t);
      // The puppet's counterpart of x, M_P(F(B(x'))): read through the same tap as the foot
      // point of a still driver is, so no motion gives exactly no displacement.
      const AtFoot base = bilinear_packed(at_foot_.data(), t);
      for (int c = 0; c < 3; ++c) {
        driver_at_[c].push_back(x[c]);
        base_[c].push_back(base.puppet_point[c]);
      }
    }
  const size_t n = pixels_.size();
  tracks_.tracked.assign(n, 0);
  for (auto& plane : direction_) plane.assign(n, 0.f);
  for (auto* plane : {&tracks_.foot[0], &tracks_.foot[1], &tracks_.q[0], &tracks_.q[1],
                      &tracks_.q[2], &tracks_.step[0], &tracks_.step[1], &tracks_.step[2],
                      &tracks_.step[3], &tracks_.step[4], &tracks_.step[5]})
    plane->assign(n, 0.f);
}

void DeformationTransfer::reset() {
  std::fill(tracks_.tracked.begin(), tracks_.tracked.end(), 0);
  rof_ = RofState{};
}

// The raw magnitudes f of puppet mask pixels [begin, end), the loop of a frame: everywhere
// without AVX2, and for the tail of the AVX2 loop (compiled for AVX2 as it stands this loop
// runs no faster: the compiler vectorises within a pixel, not across pixels).
void DeformationTransfer::magnitudes(const cv::Mat3f& delta, int begin, int end) {
  const float to_px = static_cast<float>(params_.px_per_cm);
  const Float3* D = float3s(delta);
  float* raw = raw_[0];
  FootTracks& tr = tracks_;
  for (int k = begin; k < end; ++k) {
    const int i = pixels_[k];
    const cv::Point2f start(driver_pos_[0][k], driver_pos_[1][k]);
    const Float3 d = bilinear_packed(D, bilinear_tap(delta.size(), delta.cols, start));
    const float len = std::sqrt(d.v[0] * d.v[0] + d.v[1] * d.v[1]);  // along the face
    if (len < 1e-6f) {
      raw[i] = 0;
      for (auto& plane : direction_) plane[k] = 0;
      tr.tracked[k] = 0;
      continue;
    }
    const float q[3] = {driver_at_[0][k] + d.v[0], driver_at_[1][k] + d.v[1],
                        driver_at_[2][k] + d.v[2]};
    // From the last frame's foot point moved by the last frame's tangent frame along q's
    // motion since (its first Gauss-Newton step without a lookup): GN then mostly stops at
    // its first sample. Without a last frame, from the driver position itself.
    cv::Point2f foot = start;
    if (tr.tracked[k]) {
      const float dq[3] = {q[0] - tr.q[0][k], q[1] - tr.q[1][k], q[2] - tr.q[2][k]};
      const float su[3] = {tr.step[0][k], tr.step[1][k], tr.step[2][k]};
      const float sv[3] = {tr.step[3][k], tr.step[4][k], tr.step[5][k]};
      foot = cv::Point2f(tr.foot[0][k], tr.foot[1][k]) + cv::Point2f(dot3(su, dq), dot3(sv, dq));
    }
    float offset[3];
    SurfaceFrame frame;
    const AtFoot at = bilinear_packed(at_foot_.data(), foot_point(driver_, q, foot, offset, frame));
    tr.tracked[k] = 1;
    tr.foot[0][k] = foot.x, tr.foot[1][k] = foot.y;
    for (int c = 0; c < 3; ++c)
      tr.q[c][k] = q[c], tr.step[c][k] = frame.step_u[c], tr.step[3 + c][k] = frame.step_v[c];
    // What is left of q off the driver's surface goes along in the puppet's local frame.
    rotate_between(at.driver_normal, at.puppet_normal, offset);
    const float inv = 1 / len;
    const float dir[2] = {d.v[0] * inv, d.v[1] * inv};
    direction_[0][k] = dir[0], direction_[1][k] = dir[1];
    // Along the face only, in grid pixels (the units of the paper's mesh and of its ROF
    // parameters).
    raw[i] = (dir[0] * (at.puppet_point[0] + offset[0] - base_[0][k]) +
              dir[1] * (at.puppet_point[1] + offset[1] - base_[1][k])) *
             to_px;
  }
}

#if PERSONA_X86_INTRINSICS
bool DeformationTransfer::simd_available() {
  return cpu_has_avx2_fma();
}

namespace {

// Eight bilinear taps at grid positions (u, v) on a grid of `size` with rows `stride`
// elements apart, as bilinear_tap: positions clamped to the grid.
struct Taps8 {
  __m256i offset;
  __m256 w00, w01, w10, w11;
};

PERSONA_AVX2 inline Taps8 taps8(cv::Size size, int stride, __m256 u, __m256 v) {
  const __m256 x =
      _mm256_min_ps(_mm256_max_ps(u, _mm256_setzero_ps()), _mm256_set1_ps(size.width - 1.001f));
  const __m256 y =
      _mm256_min_ps(_mm256_max_ps(v, _mm256_setzero_ps()), _mm256_set1_ps(size.height - 1.001f));
  const __m256i x0 = _mm256_cvttps_epi32(x), y0 = _mm256_cvttps_epi32(y);
  const __m256 fx = _mm256_sub_ps(x, _mm256_cvtepi32_ps(x0));
  const __m256 fy = _mm256_sub_ps(y, _mm256_cvtepi32_ps(y0));
  const __m256 one = _mm256_set1_ps(1.f);
  const __m256 gx = _mm256_sub_ps(one, fx), gy = _mm256_sub_ps(one, fy);
  return {_mm256_add_epi32(_mm256_mullo_epi32(y0, _mm256_set1_epi32(stride)), x0),
          _mm256_mul_ps(gx, gy), _mm256_mul_ps(fx, gy), _mm256_mul_ps(gx, fy),
          _mm256_mul_ps(fx, fy)};
}

// The bilinear lookup of the N packed floats of T at eight taps: out[c] for c < N.
template <class T>
PERSONA_AVX2 inline void bilinear8(const T* data, int stride, const Taps8& t, __m256* out) {
  constexpr int N = sizeof(T) / sizeof(float);
  const float* f = reinterpret_cast<const float*>(data);
  const __m256i a = _mm256_mullo_epi32(t.offset, _mm256_set1_epi32(N));
  const __m256i b = _mm256_add_epi32(a, _mm256_set1_epi32(stride * N));
  for (int c = 0; c < N; ++c) {
    __m256 r = _mm256_mul_ps(t.w00, _mm256_i32gather_ps(f + c, a, 4));
    r = _mm256_fmadd_ps(t.w01, _mm256_i32gather_ps(f + N + c, a, 4), r);
    r = _mm256_fmadd_ps(t.w10, _mm256_i32gather_ps(f + c, b, 4), r);
    out[c] = _mm256_fmadd_ps(t.w11, _mm256_i32gather_ps(f + N + c, b, 4), r);
  }
}

// r[j] holds lane j's eight values; afterwards r[c] holds value c of the eight lanes.
PERSONA_AVX2 inline void transpose8(__m256* r) {
  __m256 t[8], u[8];
  for (int i = 0; i < 8; i += 2) {
    t[i] = _mm256_unpacklo_ps(r[i], r[i + 1]);
    t[i + 1] = _mm256_unpackhi_ps(r[i], r[i + 1]);
  }
  for (int i = 0; i < 8; i += 4) {
    u[i] = _mm256_shuffle_ps(t[i], t[i + 2], 0x44);
    u[i + 1] = _mm256_shuffle_ps(t[i], t[i + 2], 0xEE);
    u[i + 2] = _mm256_shuffle_ps(t[i + 1], t[i + 3], 0x44);
    u[i + 3] = _mm256_shuffle_ps(t[i + 1], t[i + 3], 0xEE);
  }
  for (int i = 0; i < 4; ++i) {
    r[i] = _mm256_permute2f128_ps(u[i], u[i + 4], 0x20);
    r[i + 4] = _mm256_permute2f128_ps(u[i], u[i + 4], 0x31);
  }
}

// bilinear8() for a struct of nine floats, read a lane at a time: a tap's two neighbours in a
// row are 18 contiguous floats, so four loads and a transpose do the work of 36 gathers. The
// same products in the same order: the same values as bilinear8().
template <class T>
PERSONA_AVX2 inline void bilinear8_by_lane(const T* data, int stride, const Taps8& t, __m256* out) {
  constexpr int N = 9;
  static_assert(sizeof(T) == N * sizeof(float));
  alignas(32) int at[8];
  alignas(32) float w[4][8], last[8];
  _mm256_store_si256(reinterpret_cast<__m256i*>(at), t.offset);
  _mm256_store_ps(w[0], t.w00);
  _mm256_store_ps(w[1], t.w01);
  _mm256_store_ps(w[2], t.w10);
  _mm256_store_ps(w[3], t.w11);
  const float* f = reinterpret_cast<const float*>(data);
  for (int j = 0; j < 8; ++j) {
    const float* a = f + N * at[j];
    const float* b = a + N * stride;
    __m256 r = _mm256_mul_ps(_mm256_broadcast_ss(&w[0][j]), _mm256_loadu_ps(a));
    r = _mm256_fmadd_ps(_mm256_broadcast_ss(&w[1][j]), _mm256_loadu_ps(a + N), r);
    r = _mm256_fmadd_ps(_mm256_broadcast_ss(&w[2][j]), _mm256_loadu_ps(b), r);
    out[j] = _mm256_fmadd_ps(_mm256_broadcast_ss(&w[3][j]), _mm256_loadu_ps(b + N), r);
    last[j] = std::fma(w[3][j], b[N + 8],
                       std::fma(w[2][j], b[8], std::fma(w[1][j], a[N + 8], w[0][j] * a[8])));
  }
  transpose8(out);
  out[8] = _mm256_load_ps(last);
}

PERSONA_AVX2 inline __m256 dot8(const __m256* a, const __m256* b) {
  return _mm256_fmadd_ps(a[0], b[0], _mm256_fmadd_ps(a[1], b[1], _mm256_mul_ps(a[2], b[2])));
}

PERSONA_AVX2 inline void cross8(const __m256* a, const __m256* b, __m256* out) {
  out[0] = _mm256_fmsub_ps(a[1], b[2], _mm256_mul_ps(a[2], b[1]));
  out[1] = _mm256_fmsub_ps(a[2], b[0], _mm256_mul_ps(a[0], b[2]));
  out[2] = _mm256_fmsub_ps(a[0], b[1], _mm256_mul_ps(a[1], b[0]));
}

}  // namespace

// The loop of magnitudes() eight pixels at a time: the same steps, its lookups as gathers
// or a lane at a time (bilinear8_by_lane).
// Gauss-Newton runs until every lane has stopped; a lane that stopped keeps its result.
PERSONA_AVX2 void DeformationTransfer::magnitudes_avx2(const cv::Mat3f& delta, int begin, int end) {
  const cv::Size dsize = driver_.points.size();
  const int W = dsize.width;
  const Float3* D = float3s(delta);
  const SurfaceFrame* frames = driver_.frames.data();
  FootTracks& tr = tracks_;
  const __m256 to_px = _mm256_set1_ps(static_cast<float>(params_.px_per_cm));
  const __m256 one = _mm256_set1_ps(1.f);
  const int max_at = dsize.area() - W - 2;  // a tap's last element stays in the tables
  constexpr int kPrefetchAhead = 16;        // pixels: two blocks (32 measured the same)
  int k = begin;
  for (; k + 8 <= end; k += 8) {
    // The tables this block's lookups read lie mostly beyond L2 (the frames and the foot
    // table take 1.7 MB each): where a block some way ahead starts its search (its pixels'
    // last feet) is known, so its cache lines are asked for now.
    if (k + kPrefetchAhead + 8 <= end) {
      alignas(32) int at[8];
      const __m256i fu = _mm256_cvttps_epi32(_mm256_max_ps(
          _mm256_loadu_ps(tr.foot[0].data() + k + kPrefetchAhead), _mm256_setzero_ps()));
      const __m256i fv = _mm256_cvttps_epi32(_mm256_max_ps(
          _mm256_loadu_ps(tr.foot[1].data() + k + kPrefetchAhead), _mm256_setzero_ps()));
      _mm256_store_si256(
          reinterpret_cast<__m256i*>(at),
          _mm256_min_epi32(_mm256_add_epi32(_mm256_mullo_epi32(fv, _mm256_set1_epi32(W)), fu),
                           _mm256_set1_epi32(max_at)));
      for (int j = 0; j < 8; ++j) {
        _mm_prefetch(reinterpret_cast<const char*>(frames + at[j]), _MM_HINT_T0);
        _mm_prefetch(reinterpret_cast<const char*>(frames + at[j] + W), _MM_HINT_T0);
        _mm_prefetch(reinterpret_cast<const char*>(at_foot_.data() + at[j]), _MM_HINT_T0);
        _mm_prefetch(reinterpret_cast<const char*>(at_foot_.data() + at[j] + W), _MM_HINT_T0);
      }
    }
    const __m256 bu = _mm256_loadu_ps(driver_pos_[0].data() + k);
    const __m256 bv = _mm256_loadu_ps(driver_pos_[1].data() + k);
    const Taps8 tb = taps8(dsize, W, bu, bv);
    __m256 d[3];
    bilinear8(D, W, tb, d);
    const __m256 len2 = _mm256_fmadd_ps(d[0], d[0], _mm256_mul_ps(d[1], d[1]));  // along the face
    const __m256 valid = _mm256_cmp_ps(len2, _mm256_set1_ps(1e-12f), _CMP_GE_OQ);
    const __m256 len = _mm256_sqrt_ps(_mm256_max_ps(len2, _mm256_set1_ps(1e-12f)));
    __m256 q[3];
    for (int c = 0; c < 3; ++c)
      q[c] = _mm256_add_ps(_mm256_loadu_ps(driver_at_[c].data() + k), d[c]);
    // The start: the last foot moved by the last frame along q's motion, else B(x').
    const __m256 tracked = _mm256_castsi256_ps(_mm256_cmpgt_epi32(
        _mm256_loadu_si256(reinterpret_cast<const __m256i*>(tr.tracked.data() + k)),
        _mm256_setzero_si256()));
    __m256 dq[3], su_last[3], sv_last[3];
    for (int c = 0; c < 3; ++c) {
      dq[c] = _mm256_sub_ps(q[c], _mm256_loadu_ps(tr.q[c].data() + k));
      su_last[c] = _mm256_loadu_ps(tr.step[c].data() + k);
      sv_last[c] = _mm256_loadu_ps(tr.step[3 + c].data() + k);
    }
    __m256 pu = _mm256_blendv_ps(
        bu, _mm256_add_ps(_mm256_loadu_ps(tr.foot[0].data() + k), dot8(su_last, dq)), tracked);
    __m256 pv = _mm256_blendv_ps(
        bv, _mm256_add_ps(_mm256_loadu_ps(tr.foot[1].data() + k), dot8(sv_last, dq)), tracked);
    // Gauss-Newton, as foot_point().
    __m256 step[6];  // the rows of the frame each lane's last step read
    for (__m256& c : step) c = _mm256_setzero_ps();
    __m256 active = valid;
    for (int it = 0; it < 8 && _mm256_movemask_ps(active); ++it) {
      __m256 m[9];
      bilinear8_by_lane(frames, W, taps8(dsize, W, pu, pv), m);
      __m256 r[3];
      for (int c = 0; c < 3; ++c) r[c] = _mm256_sub_ps(q[c], m[c]);
      __m256 su = dot8(m + 3, r), sv = dot8(m + 6, r);
      const __m256 n2 = _mm256_fmadd_ps(su, su, _mm256_mul_ps(sv, sv));
      const __m256 stop =
          it == 7 ? active
                  : _mm256_and_ps(active,
                                  _mm256_cmp_ps(n2, _mm256_set1_ps(kLinearStepPx * kLinearStepPx),
                                                _CMP_LT_OQ));
      for (int c = 0; c < 6; ++c) step[c] = _mm256_blendv_ps(step[c], m[3 + c], active);
      // A moving lane's step is at most 3 px; a stopping lane takes its step as it is.
      const __m256 scale = _mm256_blendv_ps(
          _mm256_min_ps(one, _mm256_div_ps(_mm256_set1_ps(3.f), _mm256_sqrt_ps(_mm256_max_ps(
                                                                    n2, _mm256_set1_ps(1e-30f))))),
          one, stop);
      su = _mm256_and_ps(active, _mm256_mul_ps(su, scale));
      sv = _mm256_and_ps(active, _mm256_mul_ps(sv, scale));
      pu = _mm256_add_ps(pu, su);
      pv = _mm256_add_ps(pv, sv);
      active = _mm256_andnot_ps(stop, active);
    }
    // At the foot: the offset, the puppet's point and normal at F, the driver's normal.
    const Taps8 tf = taps8(dsize, W, pu, pv);
    __m256 at[9], foot[9];
    // The surface point from the frames, whose cache lines the last Gauss-Newton step
    // has just read (a separate table of points would be one more to miss).
    bilinear8_by_lane(frames, W, tf, at);
    bilinear8_by_lane(at_foot_.data(), W, tf, foot);
    __m256 off3[3];
    for (int c = 0; c < 3; ++c) off3[c] = _mm256_sub_ps(q[c], at[c]);
    // rotate_between(driver normal, puppet normal, offset).
    const __m256 na = _mm256_div_ps(one, _mm256_sqrt_ps(dot8(foot + 6, foot + 6)));
    const __m256 nb = _mm256_div_ps(one, _mm256_sqrt_ps(dot8(foot + 3, foot + 3)));
    __m256 ua[3], ub[3], kx[3], kv[3], kkv[3];
    for (int c = 0; c < 3; ++c)
      ua[c] = _mm256_mul_ps(foot[6 + c], na), ub[c] = _mm256_mul_ps(foot[3 + c], nb);
    const __m256 cosang = dot8(ua, ub);
    const __m256 turn = _mm256_cmp_ps(cosang, _mm256_set1_ps(-0.999f), _CMP_GE_OQ);
    cross8(ua, ub, kx);
    cross8(kx, off3, kv);
    cross8(kx, kv, kkv);
    const __m256 s = _mm256_div_ps(one, _mm256_add_ps(one, cosang));
    for (int c = 0; c < 3; ++c)
      off3[c] = _mm256_blendv_ps(off3[c], _mm256_add_ps(off3[c], _mm256_fmadd_ps(kkv[c], s, kv[c])),
                                 turn);
    // f = D^ . (target - M_P(F(B(x')))) along the face, in grid pixels.
    const __m256i pix = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(pixels_.data() + k));
    const __m256 inv_len = _mm256_div_ps(one, len);
    __m256 dir[2], rel[2];
    for (int c = 0; c < 2; ++c) {
      dir[c] = _mm256_mul_ps(d[c], inv_len);
      rel[c] = _mm256_sub_ps(_mm256_add_ps(foot[c], off3[c]), _mm256_loadu_ps(base_[c].data() + k));
    }
    const __m256 f =
        _mm256_mul_ps(_mm256_fmadd_ps(dir[0], rel[0], _mm256_mul_ps(dir[1], rel[1])), to_px);
    // The tracks as vectors (a lane without motion is marked untracked: the rest of its
    // track is never read).
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(tr.tracked.data() + k),
                        _mm256_and_si256(_mm256_castps_si256(valid), _mm256_set1_epi32(1)));
    _mm256_storeu_ps(tr.foot[0].data() + k, pu);
    _mm256_storeu_ps(tr.foot[1].data() + k, pv);
    for (int c = 0; c < 3; ++c) _mm256_storeu_ps(tr.q[c].data() + k, q[c]);
    for (int c = 0; c < 6; ++c) _mm256_storeu_ps(tr.step[c].data() + k, step[c]);
    // The direction is stored by mask pixel (vector stores), f by grid pixel, a lane at a time
    // (AVX2 has no scatter); zero where D is.
    for (int c = 0; c < 2; ++c)
      _mm256_storeu_ps(direction_[c].data() + k, _mm256_and_ps(valid, dir[c]));
    alignas(32) float fs[8];
    alignas(32) int ix[8];
    _mm256_store_ps(fs, _mm256_and_ps(valid, f));
    _mm256_store_si256(reinterpret_cast<__m256i*>(ix), pix);
    float* raw = raw_[0];
    for (int j = 0; j < 8; ++j) raw[ix[j]] = fs[j];
  }
  magnitudes(delta, k, end);
}
#else
bool DeformationTransfer::simd_available() {
  return false;
}
void DeformationTransfer::magnitudes_avx2(const cv::Mat3f& delta, int begin, int end) {
  magnitudes(delta, begin, end);
}
#endif

void DeformationTransfer::set_rest(const cv::Mat2f& offset) {
  for (auto& r : rest_) r.clear();
  if (offset.empty()) return;
  if (offset.size() != puppet_.points.size())
    throw std::invalid_argument("transfer: the rest offset is not on the puppet's grid");
  const int W = offset.cols;
  for (int i : pixels_) {
    rest_[0].push_back(offset(i / W, i % W)[0]);
    rest_[1].push_back(offset(i / W, i % W)[1]);
  }
}

const cv::Mat3f& DeformationTransfer::process(const cv::Mat3f& delta) {
  assert(delta.size() == driver_.points.size() && delta.isContinuous());
  // In blocks of eight pixels, so that a pixel takes the same path (vector or tail) however
  // the threads split the work: the two differ in the last bits (FMA), and a run must not.
  const int n = static_cast<int>(pixels_.size());
  cv::parallel_for_(cv::Range(0, (n + 7) / 8), [&](const cv::Range& r) {
    const int begin = 8 * r.start, end = std::min(n, 8 * r.end);
    if (simd_)
      magnitudes_avx2(delta, begin, end);
    else
      magnitudes(delta, begin, end);
  });
  const float to_px = static_cast<float>(params_.px_per_cm);
  const cv::Mat1f& f = rof_huber(raw_, puppet_.mask, params_.rof, rof_);
  const float* fs = f[0];
  cv::Vec3f* out = displacement_[0];
  // D^ f* along the face (model +y is grid -v), lifted onto the puppet's mean surface as the
  // driver's flow was lifted onto the driver's.
  const int W = displacement_.cols;
  const bool rest = !rest_[0].empty();
  for (size_t k = 0; k < pixels_.size(); ++k) {
    const int i = pixels_[k], u = i % W, v = i / W;
    cv::Point2f to(u + direction_[0][k] * fs[i], v - direction_[1][k] * fs[i]);
    if (rest) to += cv::Point2f(rest_[0][k], rest_[1][k]);
    out[i] = bilinear(puppet_.points, to) - puppet_.points(v, u);
  }
  raw_ /= to_px;
  return displacement_;
}

}  // namespace persona
