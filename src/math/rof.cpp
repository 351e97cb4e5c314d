#include "math/rof.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>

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

const cv::Mat1f& rof_huber(const cv::Mat1f& g, const cv::Mat1b& mask, const RofParams& params,
                           RofState& state) {
  assert(g.size() == mask.size());
  const int W = g.cols, H = g.rows;
  if (state.f.size() != g.size()) {
    state.f = g.clone();
    state.px = cv::Mat1f::zeros(g.size());
    state.py = cv::Mat1f::zeros(g.size());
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
    state.px = state.px.mul(state.ex);
    state.py = state.py.mul(state.ey);
  }
  cv::Mat1f& f = state.f;
  g.copyTo(f, ~mask);
  const cv::Mat1f &ex = state.ex, &ey = state.ey, &m = state.m;
  cv::Mat1f &px = state.px, &py = state.py;

  // Alg. 3 of Chambolle & Pock: the data term is 1-strongly convex (gamma = 1) and the dual
  // of the Huber term (eps / weight)-strongly convex (delta); mu = 2 sqrt(gamma delta) / L
  // gives the steps and the extrapolation, and a linear rate 1 / (1 + mu) per iteration.
  const double lambda = std::max(params.weight, 1e-12);
  const double delta = params.epsilon / lambda;
  const double mu = 2 * std::sqrt(delta) / kL;
  const float tau = static_cast<float>(mu / 2), sigma = static_cast<float>(mu / (2 * delta));
  const float theta = static_cast<float>(1 / (1 + mu));
  const float dual_shrink = static_cast<float>(1 / (1 + sigma * delta));
  const float radius = static_cast<float>(lambda);
  const float inv_1_tau = 1 / (1 + tau);

  cv::Mat1f f_bar = f.clone();
  std::vector<float> zero(W, 0.f);

  for (int it = 0; it < params.iterations; ++it) {
    // Dual ascent: p = proj_{|p| <= weight}((p + sigma grad f_bar) / (1 + sigma delta)).
    for (int y = 0; y < H; ++y) {
      const float* fb = f_bar[y];
      const float* fd = y + 1 < H ? f_bar[y + 1] : fb;
      const float *wx = ex[y], *wy = ey[y];
      float *qx = px[y], *qy = py[y];
      for (int x = 0; x < W; ++x) {
        const float right = x + 1 < W ? fb[x + 1] : fb[x];
        const float ax = (qx[x] + sigma * (right - fb[x])) * dual_shrink * wx[x];
        const float ay = (qy[x] + sigma * (fd[x] - fb[x])) * dual_shrink * wy[x];
        const float n2 = ax * ax + ay * ay;
        const float s = n2 > radius * radius ? radius / std::sqrt(n2) : 1.f;
        qx[x] = ax * s;
        qy[x] = ay * s;
      }
    }
    // Primal descent with the proximal step of the data term; div p = -grad^T p.
    for (int y = 0; y < H; ++y) {
      const float *qx = px[y], *qy = py[y];
      const float* qu = y > 0 ? py[y - 1] : zero.data();
      const float *gy = g[y], *my = m[y];
      float *fy = f[y], *fby = f_bar[y];
      for (int x = 0; x < W; ++x) {
        const float div = qx[x] - (x > 0 ? qx[x - 1] : 0.f) + qy[x] - qu[x];
        const float step = (fy[x] + tau * (div + gy[x])) * inv_1_tau;
        const float next = my[x] * step + (1 - my[x]) * fy[x];
        fby[x] = next + theta * (next - fy[x]);
        fy[x] = next;
      }
    }
  }
  return f;
}

}  // namespace persona
