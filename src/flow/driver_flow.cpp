#include "flow/driver_flow.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <cstdint>
#include <cstring>

#include <Eigen/Dense>
#include <opencv2/imgproc.hpp>

#include "face/landmarks.hpp"
#include "face/lip_mask.hpp"
#include "geometry/bilinear.hpp"
#include "geometry/warp.hpp"
#include "math/simd_dispatch.hpp"
#include "math/tps.hpp"

namespace persona {

DriverFlowParams DriverFlowParams::from_config(const Config& cfg) {
  DriverFlowParams p;
  p.level = static_cast<int>(cfg.integer("driver_flow.level", 0, 3));
  p.alpha = cfg.real("driver_flow.alpha", 0.0, 1000.0);
  p.delta = cfg.real("driver_flow.delta", 0.0, 1000.0);
  p.gamma = cfg.real("driver_flow.gamma", 0.0, 1000.0);
  p.fixed_point_iterations =
      static_cast<int>(cfg.integer("driver_flow.fixed_point_iterations", 1, 100));
  p.sor_iterations = static_cast<int>(cfg.integer("driver_flow.sor_iterations", 1, 100));
  p.max_refinement_px = cfg.real("driver_flow.max_refinement_px", 0.0, 100.0);
  p.mouth_margin_px = cfg.real("driver_flow.mouth_margin_px", -1.0, 100.0);
  p.tps_lambda = cfg.real("driver_flow.tps_lambda", 0.0, 1e9);
  p.tps_step = static_cast<int>(cfg.integer("driver_flow.tps_step", 1, 64));
  p.frontalize = FrontalizeParams::from_config(cfg);
  return p;
}

namespace {

// The normal equations of the fit on the pixels seen: A = sum b b^T and c = sum b I over
// them, b the basis values at a pixel. Summed a grid row at a time in float (RowSums), and
// across rows in double.
struct RowSums {
  float a[kMaxAppearanceRank][kMaxAppearanceRank] = {};  // upper triangle
  float c[kMaxAppearanceRank] = {};
};

struct FitInput {
  const float* basis;  // k rows of n
  int k, n;
  const float* image;
  const uchar *vis, *mask;
};

void add_pixels(const FitInput& in, int begin, int end, RowSums& s) {
  for (int i = begin; i < end; ++i) {
    if (!in.vis[i] || !in.mask[i]) continue;
    for (int r = 0; r < in.k; ++r) {
      const float v = in.basis[r * in.n + i];
      for (int q = r; q < in.k; ++q) s.a[r][q] += v * in.basis[q * in.n + i];
      s.c[r] += v * in.image[i];
    }
  }
}

void add_row(const FitInput& in, const RowSums& s, Eigen::MatrixXd& A, Eigen::VectorXd& c) {
  for (int r = 0; r < in.k; ++r) {
    for (int q = r; q < in.k; ++q) A(r, q) += s.a[r][q];
    c[r] += s.c[r];
  }
}

#if PERSONA_X86_INTRINSICS
// Pixels [begin, end) for the paper's rank 4, eight at a time (the 14 sums in registers).
PERSONA_AVX2 void add_pixels4_avx2(const FitInput& in, int begin, int end, RowSums& s) {
  constexpr int K = 4;
  assert(in.k == K);
  __m256 a[10], d[K];
  for (__m256& v : a) v = _mm256_setzero_ps();
  for (__m256& v : d) v = _mm256_setzero_ps();
  int i = begin;
  for (; i + 8 <= end; i += 8) {
    const __m128i seen8 =
        _mm_and_si128(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(in.vis + i)),
                      _mm_loadl_epi64(reinterpret_cast<const __m128i*>(in.mask + i)));
    const __m256 seen = _mm256_castsi256_ps(
        _mm256_cmpgt_epi32(_mm256_cvtepu8_epi32(seen8), _mm256_setzero_si256()));
    __m256 b[K];
    for (int r = 0; r < K; ++r) b[r] = _mm256_loadu_ps(in.basis + r * in.n + i);
    const __m256 image = _mm256_and_ps(seen, _mm256_loadu_ps(in.image + i));
    for (int r = 0, t = 0; r < K; ++r) {
      const __m256 v = _mm256_and_ps(seen, b[r]);
      for (int q = r; q < K; ++q, ++t) a[t] = _mm256_fmadd_ps(v, b[q], a[t]);
      d[r] = _mm256_fmadd_ps(b[r], image, d[r]);
    }
  }
  alignas(32) float lanes[8];
  for (int r = 0, t = 0; r < K; ++r) {
    for (int q = r; q < K; ++q, ++t) {
      _mm256_store_ps(lanes, a[t]);
      for (float x : lanes) s.a[r][q] += x;
    }
    _mm256_store_ps(lanes, d[r]);
    for (float x : lanes) s.c[r] += x;
  }
  add_pixels(in, i, end, s);
}
#endif

}  // namespace

cv::Mat1f relight(const cv::Mat1f& frontal, const cv::Mat1b& visible, const PersonaModel& m,
                  bool simd) {
  assert(frontal.isContinuous() && visible.isContinuous() && m.mask.isContinuous());
  const int k = m.appearance_basis.rows, n = static_cast<int>(frontal.total());
  assert(k >= 1 && k <= kMaxAppearanceRank);
  const float* basis = m.appearance_basis[0];
  // The fit on the pixels the frame saw, by its normal equations (k x k).
  const FitInput in{basis, k, n, frontal[0], visible[0], m.mask[0]};
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(k, k);
  Eigen::VectorXd c = Eigen::VectorXd::Zero(k);
  auto* const add = PERSONA_KERNEL(simd && k == 4, add_pixels4_avx2, add_pixels);
  for (int row = 0; row < n; row += frontal.cols) {
    RowSums sums;
    add(in, row, row + frontal.cols, sums);
    add_row(in, sums, A, c);
  }
  const Eigen::VectorXd coef = A.selfadjointView<Eigen::Lower>().ldlt().solve(c);
  // The fit, a basis image at a time (loops that vectorise), kept inside the face.
  cv::Mat1f out(frontal.size());
  float* f = out[0];
  for (int r = 0; r < k; ++r) {
    const float w = static_cast<float>(coef[r]), *b = basis + static_cast<size_t>(r) * n;
    if (r == 0)
      for (int i = 0; i < n; ++i) f[i] = w * b[i];
    else
      for (int i = 0; i < n; ++i) f[i] += w * b[i];
  }
  const uchar* inside = m.mask[0];
  const float* seen = frontal[0];
  for (int i = 0; i < n; ++i)
    if (!inside[i]) f[i] = seen[i];
  return out;
}

namespace {

// Pixels [begin, end) of grid row v of lift_flow(); `d` the row's output (3 floats a pixel).
void lift_row(const cv::Vec2f* flow, const cv::Mat1f& depth, int v, int begin, int end, float inv,
              float* d) {
  const int stride = static_cast<int>(depth.step1());
  for (int u = begin; u < end; ++u) {
    const cv::Vec2f f = flow[u];
    const float to =
        bilinear(depth[0], bilinear_tap(depth.size(), stride, cv::Point2f(u + f[0], v + f[1])));
    d[3 * u] = f[0] * inv;
    d[3 * u + 1] = -f[1] * inv;
    d[3 * u + 2] = to - depth(v, u);
  }
}

#if PERSONA_X86_INTRINSICS
// The eight x and the eight y of eight interleaved (x, y) pairs.
PERSONA_AVX2_EXACT inline void deinterleave8(const float* xy, __m256& x, __m256& y) {
  const __m256 a = _mm256_loadu_ps(xy), b = _mm256_loadu_ps(xy + 8);
  x = _mm256_castpd_ps(
      _mm256_permute4x64_pd(_mm256_castps_pd(_mm256_shuffle_ps(a, b, 0x88)), 0xD8));
  y = _mm256_castpd_ps(
      _mm256_permute4x64_pd(_mm256_castps_pd(_mm256_shuffle_ps(a, b, 0xDD)), 0xD8));
}

// lift_row() eight pixels at a time, in its arithmetic and order (bit-identical).
PERSONA_AVX2_EXACT void lift_row_avx2(const cv::Vec2f* flow, const cv::Mat1f& depth, int v,
                                      int begin, int end, float inv, float* d) {
  const int stride = static_cast<int>(depth.step1());
  const float* z = depth[0];
  const __m256 hi_x = _mm256_set1_ps(depth.cols - 1.001f),
               hi_y = _mm256_set1_ps(depth.rows - 1.001f);
  const __m256 zero = _mm256_setzero_ps(), one = _mm256_set1_ps(1.f),
               row = _mm256_set1_ps(float(v));
  const __m256 scale = _mm256_set1_ps(inv), sign = _mm256_set1_ps(-0.f);
  const __m256i lanes = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
  int u = begin;
  for (; u + 8 <= end; u += 8) {
    __m256 fx, fy;
    deinterleave8(flow[u].val, fx, fy);
    const __m256 col = _mm256_cvtepi32_ps(_mm256_add_epi32(_mm256_set1_epi32(u), lanes));
    const __m256 x = _mm256_min_ps(_mm256_max_ps(_mm256_add_ps(col, fx), zero), hi_x);
    const __m256 y = _mm256_min_ps(_mm256_max_ps(_mm256_add_ps(row, fy), zero), hi_y);
    const __m256i x0 = _mm256_cvttps_epi32(x), y0 = _mm256_cvttps_epi32(y);
    const __m256 ax = _mm256_sub_ps(x, _mm256_cvtepi32_ps(x0));
    const __m256 ay = _mm256_sub_ps(y, _mm256_cvtepi32_ps(y0));
    const __m256i at = _mm256_add_epi32(_mm256_mullo_epi32(y0, _mm256_set1_epi32(stride)), x0);
    const __m256 gx = _mm256_sub_ps(one, ax), gy = _mm256_sub_ps(one, ay);
    const __m256 top = _mm256_add_ps(_mm256_mul_ps(gx, _mm256_i32gather_ps(z, at, 4)),
                                     _mm256_mul_ps(ax, _mm256_i32gather_ps(z + 1, at, 4)));
    const __m256 bottom =
        _mm256_add_ps(_mm256_mul_ps(gx, _mm256_i32gather_ps(z + stride, at, 4)),
                      _mm256_mul_ps(ax, _mm256_i32gather_ps(z + stride + 1, at, 4)));
    const __m256 to = _mm256_add_ps(_mm256_mul_ps(gy, top), _mm256_mul_ps(ay, bottom));
    alignas(32) float out[3][8];
    _mm256_store_ps(out[0], _mm256_mul_ps(fx, scale));
    _mm256_store_ps(out[1], _mm256_mul_ps(_mm256_xor_ps(fy, sign), scale));
    _mm256_store_ps(out[2], _mm256_sub_ps(to, _mm256_loadu_ps(depth[v] + u)));
    for (int j = 0; j < 8; ++j)
      for (int c = 0; c < 3; ++c) d[3 * (u + j) + c] = out[c][j];
  }
  lift_row(flow, depth, v, u, end, inv, d);
}
#endif

}  // namespace

cv::Mat3f lift_flow(const cv::Mat2f& flow, const cv::Mat1f& depth, const CanonicalGrid& grid,
                    bool simd) {
  // grid.point(u + fx, v + fy, depth there) - grid.point(u, v, depth here), term by term:
  // the grid's x and y are linear in u and v.
  assert(flow.size() == depth.size());
  const float inv = static_cast<float>(1 / grid.px_per_cm);
  cv::Mat3f delta(flow.size());
  auto* const row = PERSONA_KERNEL(simd, lift_row_avx2, lift_row);
  for (int v = 0; v < flow.rows; ++v) row(flow[v], depth, v, 0, flow.cols, inv, delta[v][0].val);
  return delta;
}

namespace {

// Pixels [begin, end) of limit_refinement(), as interleaved (x, y) floats.
void limit_pixels(float* f, const float* init, const uchar* visible, const float* weight, int begin,
                  int end, float cap) {
  for (int i = begin; i < end; ++i) {
    cv::Vec2f d = visible[i] ? cv::Vec2f(f[2 * i] - init[2 * i], f[2 * i + 1] - init[2 * i + 1])
                             : cv::Vec2f(0, 0);
    const float len = std::sqrt(d[0] * d[0] + d[1] * d[1]);
    if (len > cap) d *= cap / len;
    f[2 * i] = init[2 * i] + weight[i] * d[0];
    f[2 * i + 1] = init[2 * i + 1] + weight[i] * d[1];
  }
}

#if PERSONA_X86_INTRINSICS
// limit_pixels() four pixels (eight floats) at a time, in its arithmetic (bit-identical): a
// pixel's length and weight fill both of its lanes.
PERSONA_AVX2_EXACT void limit_pixels_avx2(float* f, const float* init, const uchar* visible,
                                          const float* weight, int begin, int end, float cap) {
  const __m256 limit = _mm256_set1_ps(cap);
  const __m256i pairs = _mm256_setr_epi32(0, 0, 1, 1, 2, 2, 3, 3);
  int i = begin;
  for (; i + 4 <= end; i += 4) {
    std::uint32_t seen4;
    std::memcpy(&seen4, visible + i, 4);
    const __m256i seen = _mm256_cmpgt_epi32(
        _mm256_permutevar8x32_epi32(_mm256_cvtepu8_epi32(_mm_cvtsi32_si128(int(seen4))), pairs),
        _mm256_setzero_si256());
    const __m256 start = _mm256_loadu_ps(init + 2 * i);
    const __m256 d =
        _mm256_and_ps(_mm256_castsi256_ps(seen), _mm256_sub_ps(_mm256_loadu_ps(f + 2 * i), start));
    const __m256 sq = _mm256_mul_ps(d, d);
    // x^2 + y^2 in both lanes of a pixel (the sum is the same either way round).
    const __m256 len = _mm256_sqrt_ps(_mm256_add_ps(sq, _mm256_permute_ps(sq, 0xB1)));
    const __m256 capped = _mm256_mul_ps(d, _mm256_div_ps(limit, len));
    const __m256 kept = _mm256_blendv_ps(d, capped, _mm256_cmp_ps(len, limit, _CMP_GT_OQ));
    const __m256 w = _mm256_castsi256_ps(_mm256_permutevar8x32_epi32(
        _mm256_castps_si256(_mm256_castps128_ps256(_mm_loadu_ps(weight + i))), pairs));
    _mm256_storeu_ps(f + 2 * i, _mm256_add_ps(start, _mm256_mul_ps(w, kept)));
  }
  limit_pixels(f, init, visible, weight, i, end, cap);
}
#endif

}  // namespace

void limit_refinement(cv::Mat2f& flow, const cv::Mat2f& init, const cv::Mat1b& visible,
                      const cv::Mat1f& weight, float max_px, bool simd) {
  assert(flow.isContinuous() && init.isContinuous() && visible.isContinuous() &&
         weight.isContinuous());
  assert(init.size() == flow.size() && visible.size() == flow.size() &&
         weight.size() == flow.size());
  auto* const run = PERSONA_KERNEL(simd, limit_pixels_avx2, limit_pixels);
  run(flow[0][0].val, init[0][0].val, visible[0], weight[0], 0, static_cast<int>(flow.total()),
      max_px);
}

PERSONA_SIMD_DISPATCH void halve_flow(const cv::Mat2f& flow, cv::Mat2f& half) {
  assert(flow.rows % 2 == 0 && flow.cols % 2 == 0);
  half.create(flow.rows / 2, flow.cols / 2);
  for (int v = 0; v < half.rows; ++v) {
    const float* __restrict a = flow[2 * v][0].val, * __restrict b = flow[2 * v + 1][0].val;
    float* __restrict out = half[v][0].val;
    for (int i = 0; i < half.cols; ++i)
      for (int c = 0; c < 2; ++c)
        out[2 * i + c] =
            (a[4 * i + c] + a[4 * i + 2 + c] + b[4 * i + c] + b[4 * i + 2 + c]) * 0.125f;
  }
}

PERSONA_SIMD_DISPATCH void double_flow(const cv::Mat2f& half, cv::Mat2f& flow) {
  const int w = half.cols, h = half.rows;
  flow.create(2 * h, 2 * w);
  std::vector<float> mixed(2 * (w + 2));
  for (int y = 0; y < 2 * h; ++y) {
    // The rows above and below this one's centre, and its weight on the lower.
    const int i = y / 2, up = y % 2 ? i : std::max(i - 1, 0),
              down = y % 2 ? std::min(i + 1, h - 1) : i;
    const float wd = y % 2 ? 0.25f : 0.75f, wu = 1 - wd;
    const float* __restrict a = half[up][0].val, * __restrict b = half[down][0].val;
    float* __restrict m = mixed.data() + 2;  // m[-2, -1] and m[2w, 2w + 1] repeat the border
    for (int k = 0; k < 2 * w; ++k) m[k] = 2 * (wu * a[k] + wd * b[k]);
    m[-2] = m[0], m[-1] = m[1], m[2 * w] = m[2 * w - 2], m[2 * w + 1] = m[2 * w - 1];
    float* __restrict out = flow[y][0].val;
    for (int j = 0; j < w; ++j)
      for (int c = 0; c < 2; ++c) {
        out[4 * j + c] = 0.25f * m[2 * j - 2 + c] + 0.75f * m[2 * j + c];
        out[4 * j + 2 + c] = 0.75f * m[2 * j + c] + 0.25f * m[2 * j + 2 + c];
      }
  }
}

namespace {

// A flow's x and y scaled, as for a grid of another size (cv::multiply by a two-channel
// Scalar took 0.05 ms at the grid's size; this loop vectorises).
void scale_flow(cv::Mat2f& flow, float sx, float sy) {
  for (int v = 0; v < flow.rows; ++v) {
    float* f = flow[v][0].val;
    for (int i = 0; i < 2 * flow.cols; i += 2) f[i] *= sx, f[i + 1] *= sy;
  }
}

}  // namespace

DriverFlow::DriverFlow(const PersonaModel& driver, const DriverFlowParams& params)
    : driver_(driver),
      params_(params),
      shape_(frontalization_shape(FaceShape{driver.mean_depth, driver.mask}, driver.mean_fiducials,
                                  driver.grid)),
      tps_(fiducials49(driver.mean_fiducials), params.tps_lambda),
      tps_nodes_(tps_, driver.grid.size(), params.tps_step),
      refine_(VariationalParams{static_cast<float>(params.alpha), static_cast<float>(params.delta),
                                static_cast<float>(params.gamma), params.fixed_point_iterations,
                                params.sor_iterations}) {
  driver.mask.convertTo(weight_, CV_32F, 1.0 / 255);
  if (params.mouth_margin_px >= 0) {
    // Lips that part uncover what the mean expression does not show (the mouth's interior):
    // brightness constancy fails there, and a smooth flow from lips that meet in the mean to
    // lips apart in the frame pulls them back together. Their motion is the fiducials' alone.
    weight_.setTo(
        0, outer_lip_mask(driver.mean_fiducials, weight_.size(), cvRound(params.mouth_margin_px)));
  }
  cv::GaussianBlur(weight_, weight_, cv::Size(0, 0), 3.0);
}

cv::Mat2f DriverFlow::flow(const cv::Mat1f& frontal, const cv::Mat1b& visible,
                           const cv::Mat2f& init) {
  result_.projection = relight(frontal, visible, driver_);
  result_.projection.convertTo(from8_, CV_8U);
  frontal.convertTo(to8_, CV_8U);
  // The fiducials' TPS has the motion to within a pixel or two: a variational flow on one
  // level, started from it, refines it (a coarse-to-fine search would look again for what
  // the TPS already knows). On the grid downsampled `level` times (config: why half size).
  cv::Mat2f f;
  if (params_.level == 0) {
    f = init.clone();
    refine_.refine(from8_, to8_, f);
  } else {
    const double s = std::ldexp(1.0, -params_.level);
    const cv::Size small(std::max(1, cvRound(init.cols * s)), std::max(1, cvRound(init.rows * s)));
    const double sx = double(small.width) / init.cols, sy = double(small.height) / init.rows;
    cv::resize(from8_, from_small_, small, 0, 0, cv::INTER_AREA);
    cv::resize(to8_, to_small_, small, 0, 0, cv::INTER_AREA);
    // The config's half size on an even grid in one pass each way (cv::resize took 0.07 ms).
    const bool halved = params_.level == 1 && init.cols % 2 == 0 && init.rows % 2 == 0;
    if (halved) {
      halve_flow(init, flow_small_);
    } else {
      cv::resize(init, flow_small_, small, 0, 0, cv::INTER_AREA);
      scale_flow(flow_small_, float(sx), float(sy));
    }
    flow_small_.copyTo(init_small_);
    refine_.refine(from_small_, to_small_, flow_small_);
    // Only the refinement goes through the coarse grid: the TPS keeps its full resolution
    // (resampled whole, its detail where fiducials are a few px apart was blurred).
    flow_small_ -= init_small_;
    if (halved) {
      double_flow(flow_small_, f);
    } else {
      cv::resize(flow_small_, f, init.size(), 0, 0, cv::INTER_LINEAR);
      scale_flow(f, float(1 / sx), float(1 / sy));
    }
    f += init;
  }
  limit_refinement(f, init, visible, weight_, static_cast<float>(params_.max_refinement_px));
  return f;
}

const DriverFlow::Result& DriverFlow::process(const cv::Mat& frame,
                                              const std::vector<cv::Point2f>& landmarks,
                                              const Pose& pose, const Camera& camera) {
  const CanonicalGrid& grid = driver_.grid;
  Result& r = result_;
  cv::Mat2f& map = map_;
  frontal_map(pose, camera, frame.size(), shape_, grid, params_.frontalize, map, r.visible);
  // Warped first, then gray: the grid has a fraction of a frame's pixels (a 720p frame
  // converted whole costs more than the warp).
  cv::remap(frame, warped_, map, cv::noArray(), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
  cv::cvtColor(warped_, gray8_, cv::COLOR_BGR2GRAY);
  gray8_.convertTo(r.frontal, CV_32F);

  // The initial flow: the TPS taking the mean fiducials to where this frame's are on the grid.
  std::vector<cv::Point2f>& now = r.fiducials;
  now.clear();
  for (int i : kFiducialIndices)
    now.push_back(invert_map(map, landmarks[i], driver_.mean_fiducials[i]));
  const cv::Mat2f init = displacement_from_map(ThinPlateSpline(tps_, now).map(tps_nodes_));

  r.flow = flow(r.frontal, r.visible, init);
  r.delta = lift_flow(r.flow, driver_.mean_depth, grid);
  return r;
}

}  // namespace persona
