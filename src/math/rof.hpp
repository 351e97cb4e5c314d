// ROF denoising with the Huber norm (paper §4, the deformation magnitude f): the minimiser of
//   E(f) = weight * sum_x H_eps(grad f(x)) + 1/2 * sum_x (f(x) - g(x))^2,
//   H_eps(v) = |v|^2 / (2 eps) for |v| <= eps, |v| - eps / 2 otherwise,
// over the pixels of a mask (forward differences between mask pixels: Neumann boundary at
// the mask's edge; outside it f = g). Solved by the primal-dual algorithm of
// Chambolle & Pock (2011) in its linearly converging form (Alg. 3: both terms strongly convex),
// warm-started from the previous solution's dual field.
#pragma once

#include <vector>

#include <opencv2/core.hpp>

namespace persona {

struct RofParams {
  double weight = 1.0;    ///< TV weight (paper §6: 1)
  double epsilon = 0.05;  ///< Huber epsilon (paper §6: 0.05), in the units of f
  int iterations = 30;    ///< primal-dual iterations per solve, at most
  /// The solve stops early once an iteration changes f by less than this fraction of |f|
  /// (L2 over the mask); 0 runs every iteration. At the linear rate of the solver (about
  /// 0.86 per iteration at the paper's parameters) the distance left to the minimum is
  /// about 7x the last change.
  double tolerance = 0;
};

/// Solver state kept between frames: the primal solution, its dual field, and the planes
/// derived from the mask (rebuilt only when the mask changes). The planes carry one row and
/// column of zeros past the image (at the top and left for the dual field, at the bottom and
/// right for the extrapolated f) so the inner loops need no border tests.
struct RofState {
  cv::Mat1f f;          ///< the last solution (f = g outside the mask)
  cv::Mat1f px, py;     ///< its dual variable (the scaled gradient direction), padded
  cv::Mat1f f_bar;      ///< the extrapolated primal, padded
  cv::Mat1b mask;       ///< the mask the planes below were made from
  cv::Mat1f ex, ey, m;  ///< 1 on edges between two mask pixels, and on mask pixels; else 0
  cv::Rect roi;         ///< the mask's bounding box: nothing changes outside it
  /// Per row of `roi`, the columns from its first mask pixel to past its last (empty: none):
  /// every dual and primal that can change lies there.
  std::vector<cv::Vec2i> spans;
  int iterations = 0;  ///< iterations the last solve ran
};

/// Denoises g (CV_32F) inside mask (CV_8U, 255 = data). `state` warm-starts the solve when it
/// matches g's size (its dual field, and f = g + div p) and is updated to the new solution.
/// Returns state.f.
const cv::Mat1f& rof_huber(const cv::Mat1f& g, const cv::Mat1b& mask, const RofParams& params,
                           RofState& state);

/// E(f) as defined above, for tests and convergence checks.
double rof_huber_energy(const cv::Mat1f& f, const cv::Mat1f& g, const cv::Mat1b& mask,
                        const RofParams& params);

}  // namespace persona
