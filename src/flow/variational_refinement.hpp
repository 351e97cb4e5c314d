// Variational refinement of a dense flow (Brox et al. 2004, in the form of OpenCV's
// VariationalRefinement, which DIS uses as its last step): brightness and gradient constancy
// under a robust penalty, normalised by the image gradient, plus a robust smoothness term,
// linearised once around the initial flow and solved by lagged fixed-point iterations, each
// a few red-black SOR sweeps. The same energy and discretisation as OpenCV's (its results to
// within rounding: tests/core/test_variational_refinement.cpp), in two thirds of its time on
// the driver's half-size grid (perf_kernels' BM_VariationalRefinement): everything stays in
// the checkerboard layout, and one pass builds a fixed-point iteration's system where
// OpenCV makes six.
#pragma once

#include <memory>

#include <opencv2/core.hpp>

namespace persona {

struct VariationalParams {
  float alpha = 20;                ///< smoothness weight
  float delta = 5;                 ///< brightness-constancy weight
  float gamma = 10;                ///< gradient-constancy weight
  int fixed_point_iterations = 5;  ///< outer iterations (the robust weights re-evaluated)
  int sor_iterations = 5;          ///< red-black SOR sweeps per outer iteration
  float omega = 1.6f;              ///< SOR relaxation (OpenCV's default)
  float zeta = 0.1f;               ///< gradient normalisation and diagonal regularisation
  float epsilon = 0.001f;          ///< robust penalty sqrt(s^2 + epsilon^2)
};

class VariationalRefinement {
 public:
  explicit VariationalRefinement(const VariationalParams& params);
  ~VariationalRefinement();

  /// Refines `flow` (from(x) ~ to(x + flow(x)), px) in place. `from` and `to` are one-channel,
  /// 8-bit or float, of the flow's size (at least 2 x 2).
  void refine(const cv::Mat& from, const cv::Mat& to, cv::Mat2f& flow);

  /// The solver's planes in their checkerboard layout (defined with the solver).
  struct Planes;

 private:
  VariationalParams p_;
  std::unique_ptr<Planes> planes_;
  cv::Size size_;
  // The linearisation's planes, with a border one pixel wide: the mean image and the
  // difference, their derivatives, the normalisations' inverses, the initial flow, and
  // 1 where a pixel has a right (lower) neighbour.
  cv::Mat1f mean_, diff_, dx_, dy_, dxx_, dxy_, dyy_, dxz_, dyz_, inv_[3], u_, v_, right_, down_;
  cv::Mat1f from_f_, to_f_, warped_;
};

}  // namespace persona
