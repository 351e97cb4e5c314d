// Smooth thin-plate spline (paper eq. 1): r : R^2 -> R^2 minimising
//   sum_k |dst_k - r(src_k)|^2 + lambda * J(r),
// with radial basis phi(d) = d^2 log d, solved as one linear system ([23]):
//   [K + lambda I   P] [w]   [dst]
//   [P^T            0] [a] = [ 0 ],   K_ij = phi(|src_i - src_j|), P = [1 x y].
// Lambda convention: J(r) = w^T K w per coordinate (= integral(r_xx^2 + 2 r_xy^2 + r_yy^2)
// / 8 pi), the usual Bookstein / OpenCV convention; coordinates are in pixels, so lambda
// is in px^2 and a value such as the paper's 10 is a mild smoothing of fiducial noise.
#pragma once

#include <memory>
#include <vector>

#include <opencv2/core.hpp>

namespace persona {

/// The linear system of the splines from fixed source points, factorised once: a spline to
/// each new set of targets is then a few small matrix products (the driver flow fits one from
/// the driver's mean fiducials every frame). The same arithmetic as a spline fitted whole.
class TpsSystem {
 public:
  /// Throws std::invalid_argument for fewer than 3 points, non-finite values, negative
  /// lambda, collinear points, or (with lambda = 0) duplicate points.
  TpsSystem(const std::vector<cv::Point2f>& src, double lambda);
  ~TpsSystem();
  TpsSystem(TpsSystem&&) noexcept;
  TpsSystem& operator=(TpsSystem&&) noexcept;

  int size() const { return static_cast<int>(ctrl_.size()); }
  const std::vector<cv::Point2d>& points() const { return ctrl_; }

 private:
  friend class ThinPlateSpline;
  struct Factors;
  std::vector<cv::Point2d> ctrl_;
  std::unique_ptr<Factors> factors_;
};

/// The radial basis of a system's source points tabulated at the nodes of
/// ThinPlateSpline::map(size, step): each map from these points then reads it instead of
/// evaluating n logarithms at every node (n x nodes doubles: 1.2 MB for 49 points at the
/// paper's grid with step 4).
class TpsNodes {
 public:
  TpsNodes(const TpsSystem& system, cv::Size size, int step);

 private:
  friend class ThinPlateSpline;
  std::vector<cv::Point2d> ctrl_;  // the points the basis is of
  cv::Size size_;
  std::vector<int> nx_, ny_;   // the node columns and rows
  int step_;                   // the step they are at (1: every pixel)
  std::vector<double> basis_;  // [node row][point][node column]: 2 phi(|node - point|)
};

class ThinPlateSpline {
 public:
  ThinPlateSpline() = default;
  /// Fits r with r(src[k]) ~ dst[k]. lambda = 0 interpolates. Throws std::invalid_argument
  /// for fewer than 3 points, mismatched sizes, non-finite values, negative lambda,
  /// collinear points, or (with lambda = 0) duplicate source points.
  ThinPlateSpline(const std::vector<cv::Point2f>& src, const std::vector<cv::Point2f>& dst,
                  double lambda);
  /// The same fit from a factorised system's source points (the same values to the bit).
  ThinPlateSpline(const TpsSystem& system, const std::vector<cv::Point2f>& dst);

  /// r(p), in double internally.
  cv::Point2f operator()(cv::Point2f p) const;
  /// r at every pixel centre of a grid (x = column, y = row): a map for cv::remap, rows in
  /// parallel. With step = 1, r is evaluated exactly at every pixel; with a larger step,
  /// exactly at every step-th column and row and at the last ones (so the border is never
  /// extrapolated), and bilinearly in between: r is smooth, and the cost falls by ~step^2.
  cv::Mat2f map(cv::Size size, int step = 1) const;
  /// map(size, step) from the basis tabulated at its nodes, for a spline from the points the
  /// nodes were made for (else std::invalid_argument): the same map to the bit.
  cv::Mat2f map(const TpsNodes& nodes) const;
  /// The bending energy w^T K w summed over both coordinates: the term that lambda
  /// multiplies in the objective (the integral of eq. 1 is 8 pi times it).
  double bending_energy() const;
  /// Number of control points (0 for a default-constructed spline, which is the identity).
  int size() const { return static_cast<int>(ctrl_.size()); }

 private:
  std::vector<cv::Point2d> ctrl_;                       // src points
  std::vector<cv::Vec2d> w_;                            // radial weights
  cv::Matx<double, 3, 2> affine_ = {0, 0, 1, 0, 0, 1};  // rows: 1, x, y (identity)
  double energy_ = 0;
};

}  // namespace persona
