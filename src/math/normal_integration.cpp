#include "math/normal_integration.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Sparse>
#include <Eigen/SparseCholesky>

namespace persona {

namespace {

std::string size_str(const cv::Mat& m) {
  return std::to_string(m.cols) + "x" + std::to_string(m.rows);
}

// Steepest slope a normal may imply (nz floored at 0.05): grazing or flipped normals at the
// rim of the face would otherwise produce unbounded gradients.
constexpr float kMinNz = 0.05f;

}  // namespace

cv::Mat1f integrate_normals(const cv::Mat3f& normals, const cv::Mat1b& mask, const cv::Mat1f& prior,
                            double prior_weight, const CanonicalGrid& grid) {
  if (normals.size() != mask.size() || normals.size() != prior.size() ||
      normals.size() != grid.size())
    throw std::invalid_argument("normal integration: normals " + size_str(normals) + ", mask " +
                                size_str(mask) + ", prior " + size_str(prior) +
                                " and the grid must have one size");
  if (!std::isfinite(prior_weight) || prior_weight < 0)
    throw std::invalid_argument("normal integration: prior_weight must be >= 0, got " +
                                std::to_string(prior_weight));
  const int W = normals.cols, H = normals.rows;

  // Target depth gradients in cm per grid pixel, matching shape_normals(): with X = u / s,
  // Y = -v / s, n ~ (-dz/dX, -dz/dY, 1), so dz/du = -nx / (nz s) and dz/dv = +ny / (nz s).
  cv::Mat1f gu(H, W, 0.f), gv(H, W, 0.f), conf(H, W, 0.f);
  cv::Mat1b ok(H, W, uchar(0));
  const float inv_s = static_cast<float>(1.0 / grid.px_per_cm);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const cv::Vec3f n = normals(y, x);
      if (!std::isfinite(n[0]) || !std::isfinite(n[1]) || !std::isfinite(n[2])) continue;
      const float nz = std::max(n[2], kMinNz);
      gu(y, x) = -n[0] / nz * inv_s;
      gv(y, x) = n[1] / nz * inv_s;
      conf(y, x) = nz * nz;
      ok(y, x) = 1;
    }

  // Unknowns: the mask pixels. Everything else is the Dirichlet boundary z = prior.
  cv::Mat1i index(H, W, -1);
  std::vector<int> px;  // y * W + x of each unknown
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x)
      if (mask(y, x)) index(y, x) = static_cast<int>(px.size()), px.push_back(y * W + x);
  cv::Mat1f out = prior.clone();
  const int N = static_cast<int>(px.size());
  if (N == 0) return out;

  // E = sum over grid edges (p, q) touching the mask of c_pq (z_q - z_p - t_pq)^2
  //   + w sum_mask (z - prior)^2, with t_pq the mean of the two pixels' gradients along the
  // edge (only the valid ones) and c_pq = nz^2 their confidence: a gradient -n_xy / nz
  // has an error ~ 1 / nz^2 times the normal's, so steep (rim) normals, the least reliable
  // and the ones whose errors would dominate the depth, count less. Exact gradients
  // integrate exactly whatever the weights. Its normal equations: a 5-point SPD system. A tiny
  // weight keeps it definite for a mask component that touches no boundary (pure Neumann).
  const double w = std::max(prior_weight, 1e-9);
  std::vector<Eigen::Triplet<double>> trip;
  trip.reserve(static_cast<size_t>(N) * 5);
  Eigen::VectorXd b = Eigen::VectorXd::Zero(N);
  std::vector<double> diag(N, w);
  for (int i = 0; i < N; ++i) b(i) = w * prior(px[i] / W, px[i] % W);
  const auto edge = [&](int yp, int xp, int yq, int xq, const cv::Mat1f& g) {
    const int ip = index(yp, xp), iq = index(yq, xq);
    if (ip < 0 && iq < 0) return;
    const bool vp = ip >= 0 && ok(yp, xp), vq = iq >= 0 && ok(yq, xq);
    if (!vp && !vq) return;  // no normal on either side: no data term
    const double t = vp && vq ? 0.5 * (double(g(yp, xp)) + g(yq, xq)) : vp ? g(yp, xp) : g(yq, xq);
    const double c = vp && vq ? 0.5 * (double(conf(yp, xp)) + conf(yq, xq))
                     : vp     ? conf(yp, xp)
                              : conf(yq, xq);
    if (ip >= 0) {
      diag[ip] += c;
      b(ip) -= c * t;
    }
    if (iq >= 0) {
      diag[iq] += c;
      b(iq) += c * t;
    }
    if (ip >= 0 && iq >= 0) {
      trip.emplace_back(ip, iq, -c);
      trip.emplace_back(iq, ip, -c);
    } else if (ip >= 0) {
      b(ip) += c * prior(yq, xq);
    } else {
      b(iq) += c * prior(yp, xp);
    }
  };
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      if (x + 1 < W) edge(y, x, y, x + 1, gu);
      if (y + 1 < H) edge(y, x, y + 1, x, gv);
    }
  for (int i = 0; i < N; ++i) trip.emplace_back(i, i, diag[i]);
  Eigen::SparseMatrix<double> A(N, N);
  A.setFromTriplets(trip.begin(), trip.end());

  // Direct sparse Cholesky (AMD ordering): exact, and ~0.1 s for the 35k unknowns of a face.
  const Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> solver(A);
  if (solver.info() != Eigen::Success)
    throw std::runtime_error("normal integration: factorisation of the " + std::to_string(N) +
                             "-unknown system failed");
  const Eigen::VectorXd z = solver.solve(b);
  if (solver.info() != Eigen::Success || !z.allFinite())
    throw std::runtime_error("normal integration: solve failed");
  for (int i = 0; i < N; ++i) out(px[i] / W, px[i] % W) = static_cast<float>(z(i));
  return out;
}

}  // namespace persona
