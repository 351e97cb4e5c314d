#include "math/rof.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>

namespace persona {
namespace {

// The forward-difference gradient has operator norm L <= sqrt(8) on a 2-D grid.
constexpr double kL = 2.8284271247461903;

// Differences exist only between two mask pixels.
inline bool edge_x(const cv::Mat1b& m, int y, int x) { return x + 1 < m.cols && m(y, x) && m(y, x + 1); }
inline bool edge_y(const cv::Mat1b& m, int y, int x) { return y + 1 < m.rows && m(y, x) && m(y + 1, x); }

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
  if (state.f.size() != g.size() || state.p.size() != g.size()) {
    state.f = g.clone();
    state.p = cv::Mat2f::zeros(g.size());
  }
  cv::Mat1f& f = state.f;
  cv::Mat2f& p = state.p;
  g.copyTo(f, ~mask);
  cv::Mat1f f_bar = f.clone();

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

  for (int it = 0; it < params.iterations; ++it) {
    // Dual ascent: p = proj_{|p| <= weight}((p + sigma grad f_bar) / (1 + sigma delta)).
    for (int y = 0; y < H; ++y) {
      const float* fb = f_bar[y];
      const float* fb_down = y + 1 < H ? f_bar[y + 1] : nullptr;
      cv::Vec2f* py = p[y];
      for (int x = 0; x < W; ++x) {
        const bool ex = edge_x(mask, y, x), ey = edge_y(mask, y, x);
        const float gx = ex ? fb[x + 1] - fb[x] : 0.f;
        const float gy = ey ? fb_down[x] - fb[x] : 0.f;
        float px = ex ? (py[x][0] + sigma * gx) * dual_shrink : 0.f;
        float pyv = ey ? (py[x][1] + sigma * gy) * dual_shrink : 0.f;
        const float n = std::sqrt(px * px + pyv * pyv);
        if (n > radius) {
          const float s = radius / n;
          px *= s, pyv *= s;
        }
        py[x] = {px, pyv};
      }
    }
    // Primal descent with the proximal step of the data term; div p = -grad^T p.
    for (int y = 0; y < H; ++y) {
      const cv::Vec2f* py = p[y];
      const cv::Vec2f* py_up = y > 0 ? p[y - 1] : nullptr;
      const float* gy = g[y];
      const uchar* my = mask[y];
      float* fy = f[y];
      float* fby = f_bar[y];
      for (int x = 0; x < W; ++x) {
        if (!my[x]) continue;
        const float div = py[x][0] - (x > 0 ? py[x - 1][0] : 0.f) + py[x][1] -
                          (py_up ? py_up[x][1] : 0.f);
        const float next = (fy[x] + tau * div + tau * gy[x]) / (1 + tau);
        fby[x] = next + theta * (next - fy[x]);
        fy[x] = next;
      }
    }
  }
  return f;
}

}  // namespace persona
