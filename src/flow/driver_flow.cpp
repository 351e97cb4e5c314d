#include "flow/driver_flow.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>

#include <Eigen/Dense>
#include <opencv2/imgproc.hpp>

#include "face/landmarks.hpp"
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
  p.tps_lambda = cfg.real("tps.lambda", 0.0, 1e9);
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
#if PERSONA_X86_INTRINSICS
  static const bool avx2 = cpu_has_avx2_fma();
  auto* const add = simd && avx2 && k == 4 ? add_pixels4_avx2 : add_pixels;
#else
  (void)simd;
  auto* const add = add_pixels;
#endif
  for (int row = 0; row < n; row += frontal.cols) {
    RowSums sums;
    add(in, row, row + frontal.cols, sums);
    add_row(in, sums, A, c);
  }
  const Eigen::VectorXd coef = A.selfadjointView<Eigen::Lower>().ldlt().solve(c);
  // The fit, a basis image at a time (loops that vectorise), kept inside the face.
  cv::Mat1f fit(frontal.size());
  float* f = fit[0];
  for (int r = 0; r < k; ++r) {
    const float w = static_cast<float>(coef[r]), *b = basis + static_cast<size_t>(r) * n;
    if (r == 0)
      for (int i = 0; i < n; ++i) f[i] = w * b[i];
    else
      for (int i = 0; i < n; ++i) f[i] += w * b[i];
  }
  cv::Mat1f out = frontal.clone();
  fit.copyTo(out, m.mask);
  return out;
}

cv::Mat3f lift_flow(const cv::Mat2f& flow, const cv::Mat1f& depth, const CanonicalGrid& grid) {
  // grid.point(u + fx, v + fy, depth there) - grid.point(u, v, depth here), term by term:
  // the grid's x and y are linear in u and v.
  const float inv = static_cast<float>(1 / grid.px_per_cm);
  const int stride = static_cast<int>(depth.step1());
  cv::Mat3f delta(flow.size());
  for (int v = 0; v < flow.rows; ++v)
    for (int u = 0; u < flow.cols; ++u) {
      const cv::Vec2f f = flow(v, u);
      const float to =
          bilinear(depth[0], bilinear_tap(depth.size(), stride, cv::Point2f(u + f[0], v + f[1])));
      delta(v, u) = {f[0] * inv, -f[1] * inv, to - depth(v, u)};
    }
  return delta;
}

DriverFlow::DriverFlow(const PersonaModel& driver, const DriverFlowParams& params)
    : driver_(driver),
      params_(params),
      shape_(frontalization_shape(FaceShape{driver.mean_depth, driver.mask}, driver.mean_fiducials,
                                  driver.grid)),
      refine_(cv::VariationalRefinement::create()) {
  refine_->setAlpha(static_cast<float>(params.alpha));
  refine_->setDelta(static_cast<float>(params.delta));
  refine_->setGamma(static_cast<float>(params.gamma));
  refine_->setFixedPointIterations(params.fixed_point_iterations);
  refine_->setSorIterations(params.sor_iterations);
  driver.mask.convertTo(weight_, CV_32F, 1.0 / 255);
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
    refine_->calc(from8_, to8_, f);
  } else {
    const double s = std::ldexp(1.0, -params_.level);
    const cv::Size small(std::max(1, cvRound(init.cols * s)), std::max(1, cvRound(init.rows * s)));
    const double sx = double(small.width) / init.cols, sy = double(small.height) / init.rows;
    cv::resize(from8_, from_small_, small, 0, 0, cv::INTER_AREA);
    cv::resize(to8_, to_small_, small, 0, 0, cv::INTER_AREA);
    cv::resize(init, flow_small_, small, 0, 0, cv::INTER_AREA);
    cv::multiply(flow_small_, cv::Scalar(sx, sy), flow_small_);
    refine_->calc(from_small_, to_small_, flow_small_);
    cv::resize(flow_small_, f, init.size(), 0, 0, cv::INTER_LINEAR);
    cv::multiply(f, cv::Scalar(1 / sx, 1 / sy), f);
  }
  // Where the frame did not see the face, only the fiducials know: keep the initial flow.
  const float cap = static_cast<float>(params_.max_refinement_px);
  for (int y = 0; y < f.rows; ++y)
    for (int x = 0; x < f.cols; ++x) {
      cv::Vec2f d = visible(y, x) ? f(y, x) - init(y, x) : cv::Vec2f(0, 0);
      const float len = std::sqrt(d.dot(d));
      if (len > cap) d *= cap / len;
      f(y, x) = init(y, x) + weight_(y, x) * d;
    }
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
  std::vector<cv::Point2f> mean;
  std::vector<cv::Point2f>& now = r.fiducials;
  now.clear();
  for (int i : kFiducialIndices) {
    mean.push_back(driver_.mean_fiducials[i]);
    now.push_back(invert_map(map, landmarks[i], driver_.mean_fiducials[i]));
  }
  const cv::Mat2f init = displacement_from_map(
      ThinPlateSpline(mean, now, params_.tps_lambda).map(grid.size(), params_.tps_step));

  r.flow = flow(r.frontal, r.visible, init);
  r.delta = lift_flow(r.flow, driver_.mean_depth, grid);
  return r;
}

}  // namespace persona
