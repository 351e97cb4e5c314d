#include "math/rof.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "math/simd_dispatch.hpp"

namespace persona {
namespace {

// The forward-difference gradient has operator norm L <= sqrt(8) on a 2-D grid.
constexpr double kL = 2.8284271247461903;

// Differences exist only between two mask pixels.
inline bool edge_x(const cv::Mat1b& m, int y, int x) {
  return x + 1 < m.cols && m(y, x) && m(y, x + 1);
}
inline bool edge_y(const cv::Mat1b& m, int y, int x) {
  return y + 1 < m.rows && m(y, x) && m(y + 1, x);
}

}  // namespace

double rof_huber_energy(const cv::Mat1f& f, const cv::Mat1f& g, const cv::Mat1b& mask,
                        const RofParams& params) {
  const double eps = params.epsilon;
  double e = 0;
  for (int y = 0; y < f.rows; ++y)
    for (int x = 0; x < f.cols; ++x) {
      if (!mask(y, x)) continue;
      const double gx = edge_x(mask, y, x) ? f(y, x + 1) - f(y, x) : 0.0;
      const double gy = edge_y(mask, y, x) ? f(y + 1, x) - f(y, x) : 0.0;
      const double n = std::sqrt(gx * gx + gy * gy);
      e += params.weight * (n <= eps ? n * n / (2 * eps) : n - eps / 2);
      e += 0.5 * (f(y, x) - g(y, x)) * (f(y, x) - g(y, x));
    }
  return e;
}

namespace {

struct Steps {
  float tau, sigma, theta, dual_shrink, radius, inv_1_tau;
};

// The two row kernels of an iteration, the hot loops of a frame: dispatched (simd_dispatch.hpp)
// and branch-free on the padded planes so that they vectorise.

// Dual ascent: p = proj_{|p| <= weight}((p + sigma grad f_bar) / (1 + sigma delta)).
PERSONA_SIMD_DISPATCH void dual_row(const float* __restrict fb, const float* __restrict fd,
                                    const float* __restrict wx, const float* __restrict wy,
                                    float* __restrict qx, float* __restrict qy, int n, Steps k) {
  const float r2 = k.radius * k.radius;
  for (int x = 0; x < n; ++x) {
    const float ax = (qx[x] + k.sigma * (fb[x + 1] - fb[x])) * k.dual_shrink * wx[x];
    const float ay = (qy[x] + k.sigma * (fd[x] - fb[x])) * k.dual_shrink * wy[x];
    const float s = k.radius / std::sqrt(std::max(ax * ax + ay * ay, r2));
    qx[x] = ax * s;
    qy[x] = ay * s;
  }
}

// Primal descent with the proximal step of the data term; div p = -grad^T p. qx[-1] is the
// left neighbour's (or the padding's) dual, qu the row above's.
PERSONA_SIMD_DISPATCH void primal_row(const float* __restrict qx, const float* __restrict qy,
                                      const float* __restrict qu, const float* __restrict g,
                                      const float* __restrict m, float* __restrict f,
                                      float* __restrict fb, int n, Steps k) {
  for (int x = 0; x < n; ++x) {
    const float div = qx[x] - qx[x - 1] + qy[x] - qu[x];
    const float step = (f[x] + k.tau * (div + g[x])) * k.inv_1_tau;
    const float d = m[x] * (step - f[x]);
    fb[x] = f[x] + d + k.theta * d;
    f[x] += d;
  }
}

// What an iteration changed on a row, added to `change` (sum of (f_bar - f)^2) and `size`
// (sum of f^2 over the mask). Summed in eight float lanes where the CPU has AVX2: a sum in
// one double (which the compiler may not reorder into lanes) is a chain of dependent
// additions, and cost a third of the solve.
void change_row(const float* f, const float* fb, const float* m, int n, double& change,
                double& size) {
  float c = 0, s = 0;
  for (int x = 0; x < n; ++x) {
    const float d = fb[x] - f[x];
    c += d * d;
    s += m[x] * f[x] * f[x];
  }
  change += c, size += s;
}

#if PERSONA_X86_INTRINSICS
PERSONA_AVX2 void change_row_avx2(const float* f, const float* fb, const float* m, int n,
                                  double& change, double& size) {
  __m256 c = _mm256_setzero_ps(), s = _mm256_setzero_ps();
  int x = 0;
  for (; x + 8 <= n; x += 8) {
    const __m256 fx = _mm256_loadu_ps(f + x);
    const __m256 d = _mm256_sub_ps(_mm256_loadu_ps(fb + x), fx);
    c = _mm256_fmadd_ps(d, d, c);
    s = _mm256_fmadd_ps(_mm256_mul_ps(_mm256_loadu_ps(m + x), fx), fx, s);
  }
  alignas(32) float cs[8], ss[8];
  _mm256_store_ps(cs, c), _mm256_store_ps(ss, s);
  for (int j = 0; j < 8; ++j) change += cs[j], size += ss[j];
  if (x < n) change_row(f + x, fb + x, m + x, n - x, change, size);
}
#endif

// Iterations of Alg. 3 on the mask's row spans until `max_iterations` or until an iteration
// changes f by less than `tolerance` of |f|; returns the iterations run.
int iterate(RofState& st, const cv::Mat1f& g, const Steps& k, int max_iterations,
            double tolerance) {
  const int y0 = st.roi.y, y1 = st.roi.y + st.roi.height;
  // Within an iteration, row y's dual step reads f_bar on rows y and y + 1, which the primal
  // steps of rows above have not touched yet, and row y's primal step needs the duals of
  // rows y and y - 1, just made: the two half-steps interleave row by row. Across
  // iterations, row y of the next one needs only rows up to y + 1 of this one: a block of
  // kBlock iterations sweeps the rows as a wavefront, each a row behind the one before, so
  // the planes come from memory once per block instead of once per iteration (at the
  // paper's grid they take 2.4 MB, more than these machines' 2 MB L2; the wavefront's rows
  // fit in L1). Every value is computed from the same operands as one iteration at a time:
  // the iterates are those of the plain order.
  // The change of an iteration is (f_bar - f) / theta: measured on the block's last
  // iteration as its rows are made, so the sweeps need no pass of their own.
  constexpr int kBlock = 3;
  auto* const changed = PERSONA_KERNEL(true, change_row_avx2, change_row);
  const double tol2 = tolerance * tolerance * k.theta * k.theta;
  for (int it = 0; it < max_iterations; it += kBlock) {
    const int block = std::min(kBlock, max_iterations - it);
    const bool check = tolerance > 0 && block == kBlock;
    double change = 0, size = 0;
    for (int s = y0; s < y1 + block - 1; ++s)
      for (int t = 0; t < block; ++t) {
        const int y = s - t;
        if (y < y0 || y >= y1) continue;
        const int x0 = st.spans[y - y0][0], n = st.spans[y - y0][1] - x0;
        if (n <= 0) continue;
        dual_row(st.f_bar[y] + x0, st.f_bar[y + 1] + x0, st.ex[y] + x0, st.ey[y] + x0,
                 st.px[y + 1] + 1 + x0, st.py[y + 1] + 1 + x0, n, k);
        primal_row(st.px[y + 1] + 1 + x0, st.py[y + 1] + 1 + x0, st.py[y] + 1 + x0, g[y] + x0,
                   st.m[y] + x0, st.f[y] + x0, st.f_bar[y] + x0, n, k);
        if (check && t == block - 1)
          changed(st.f[y] + x0, st.f_bar[y] + x0, st.m[y] + x0, n, change, size);
      }
    if (check && change <= tol2 * size) return it + block;
  }
  return max_iterations;
}

}  // namespace

const cv::Mat1f& rof_huber(const cv::Mat1f& g, const cv::Mat1b& mask, const RofParams& params,
                           RofState& state) {
  assert(g.size() == mask.size());
  const int W = g.cols, H = g.rows;
  if (state.f.size() != g.size()) {
    state.f = g.clone();
    state.px = cv::Mat1f::zeros(H + 1, W + 1);
    state.py = cv::Mat1f::zeros(H + 1, W + 1);
    state.f_bar = cv::Mat1f::zeros(H + 1, W + 1);
    state.mask.release();
  }
  if (state.mask.size() != mask.size() || cv::norm(state.mask, mask, cv::NORM_INF) != 0) {
    // Branch-free inner loops run over planes: edge weights and the data mask.
    state.mask = mask.clone();
    state.ex.create(H, W), state.ey.create(H, W), state.m.create(H, W);
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x) {
        state.ex(y, x) = edge_x(mask, y, x) ? 1.f : 0.f;
        state.ey(y, x) = edge_y(mask, y, x) ? 1.f : 0.f;
        state.m(y, x) = mask(y, x) ? 1.f : 0.f;
      }
    const cv::Rect inner(1, 1, W, H);
    state.px(inner) = state.px(inner).mul(state.ex);
    state.py(inner) = state.py(inner).mul(state.ey);
    state.roi = cv::boundingRect(mask);
    state.spans.assign(state.roi.height, cv::Vec2i(0, 0));
    for (int y = state.roi.y; y < state.roi.y + state.roi.height; ++y) {
      const uchar* row = mask[y];
      int first = state.roi.x, last = state.roi.x + state.roi.width - 1;
      while (first <= last && !row[first]) ++first;
      while (last >= first && !row[last]) --last;
      if (first <= last) state.spans[y - state.roi.y] = {first, last + 1};
    }
  }
  cv::Mat1f& f = state.f;
  g.copyTo(f);
  if (state.roi.empty()) {
    state.iterations = 0;
    return f;
  }
  // The warm start is the previous frame's dual field, with the primal that is optimal for it
  // on this frame's data, f = g + div p (the data term's optimality condition): starting from
  // the previous frame's f instead leaves 4-14 % (relative L2) after 30 iterations on
  // samples/aoc, where the mouth moves between frames; this start leaves < 1 %. Outside the
  // mask p is 0, so f = g there.
  for (int y = state.roi.y; y < state.roi.y + state.roi.height; ++y) {
    const float *qx = state.px[y + 1] + 1, *qy = state.py[y + 1] + 1, *qu = state.py[y] + 1;
    float* fy = f[y];
    for (int x = state.roi.x; x < state.roi.x + state.roi.width; ++x)
      fy[x] += qx[x] - qx[x - 1] + qy[x] - qu[x];
  }
  f(state.roi).copyTo(state.f_bar(state.roi));

  // Alg. 3 of Chambolle & Pock: the data term is 1-strongly convex (gamma = 1) and the dual
  // of the Huber term (eps / weight)-strongly convex (delta); mu = 2 sqrt(gamma delta) / L
  // gives the steps and the extrapolation, and a linear rate 1 / (1 + mu) per iteration.
  const double lambda = std::max(params.weight, 1e-12);
  const double delta = params.epsilon / lambda;
  const double mu = 2 * std::sqrt(delta) / kL;
  Steps k;
  k.tau = static_cast<float>(mu / 2);
  k.sigma = static_cast<float>(mu / (2 * delta));
  k.theta = static_cast<float>(1 / (1 + mu));
  k.dual_shrink = static_cast<float>(1 / (1 + k.sigma * delta));
  k.radius = static_cast<float>(lambda);
  k.inv_1_tau = 1 / (1 + k.tau);
  state.iterations = iterate(state, g, k, params.iterations, params.tolerance);
  return f;
}

}  // namespace persona
