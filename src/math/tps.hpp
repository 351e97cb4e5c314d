// Smooth thin-plate spline (paper eq. 1): r : R^2 -> R^2 minimising
//   sum_k |dst_k - r(src_k)|^2 + lambda * integral(r_xx^2 + 2 r_xy^2 + r_yy^2),
// with radial basis phi(d) = d^2 log d, solved as one linear system ([23]).
#pragma once

#include <vector>

#include <opencv2/core.hpp>

namespace persona {

class ThinPlateSpline {
 public:
  ThinPlateSpline() = default;
  /// Fits r with r(src[k]) ~ dst[k]. lambda = 0 interpolates. Throws std::invalid_argument
  /// for fewer than 3 points, mismatched sizes or collinear points.
  ThinPlateSpline(const std::vector<cv::Point2f>& src, const std::vector<cv::Point2f>& dst,
                  double lambda);

  cv::Point2f operator()(cv::Point2f p) const;
  /// r at every pixel centre of a grid (x = column, y = row): a map for cv::remap.
  cv::Mat2f map(cv::Size size) const;
  /// The bending energy term of the fitted spline (without lambda).
  double bending_energy() const;

 private:
  std::vector<cv::Point2d> ctrl_;   // src points
  std::vector<cv::Vec2d> w_;        // radial weights
  cv::Matx<double, 3, 2> affine_;   // rows: 1, x, y
};

}  // namespace persona
