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

// Iterations of Alg. 3 on the state's ROI until `max_iterations` or until an iteration
// changes f by less than `tolerance` of |f|; returns the iterations run.
int iterate(RofState& st, const cv::Mat1f& g, const Steps& k, int max_iterations,
            double tolerance) {
  const int x0 = st.roi.x, n = st.roi.width, y0 = st.roi.y, y1 = st.roi.y + st.roi.height;
  // The change of an iteration is (f_bar - f) / theta: measured after the sweep, every few
  // iterations, so that the sweeps stay free of reductions.
  constexpr int kCheckEvery = 3;
  const double tol2 = tolerance * tolerance * k.theta * k.theta;
  for (int it = 0; it < max_iterations; ++it) {
    // One sweep: row y's dual step reads f_bar on rows y and y + 1, which the primal steps
    // of rows above have not touched yet, and row y's primal step needs the duals of rows
    // y and y - 1, just made: the two half-steps of Alg. 3 interleave row by row, each
    // row's planes still in cache.
    for (int y = y0; y < y1; ++y) {
      dual_row(st.f_bar[y] + x0, st.f_bar[y + 1] + x0, st.ex[y] + x0, st.ey[y] + x0,
               st.px[y + 1] + 1 + x0, st.py[y + 1] + 1 + x0, n, k);
      primal_row(st.px[y + 1] + 1 + x0, st.py[y + 1] + 1 + x0, st.py[y] + 1 + x0, g[y] + x0,
                 st.m[y] + x0, st.f[y] + x0, st.f_bar[y] + x0, n, k);
    }
    if (tolerance <= 0 || (it + 1) % kCheckEvery) continue;
    double change = 0, size = 0;
    for (int y = y0; y < y1; ++y) {
      const float *f = st.f[y] + x0, *fb = st.f_bar[y] + x0, *m = st.m[y] + x0;
      for (int x = 0; x < n; ++x) {
        const double d = fb[x] - f[x];
        change += d * d;
        size += m[x] * double(f[x]) * f[x];
      }
    }
    if (change <= tol2 * size) return it + 1;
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
