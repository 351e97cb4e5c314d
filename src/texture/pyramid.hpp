// Laplacian pyramids and their weighted multi-scale blending (paper §5, eq. 2-3).
#pragma once

#include <vector>

#include <opencv2/core.hpp>

namespace persona {

/// Laplacian pyramid of a float image with `levels` levels, indexed as in the paper:
/// level 0 is the coarsest (the low-pass residual), level levels-1 the finest band.
std::vector<cv::Mat> laplacian_pyramid(const cv::Mat& image, int levels);

/// Inverse of laplacian_pyramid (exact up to float rounding).
cv::Mat collapse_pyramid(const std::vector<cv::Mat>& pyramid);

struct ExpressionWeightParams {
  double alpha = 1;   ///< exponent of the Laplacian response (paper §6)
  double beta = 20;   ///< decay of the uniform term over levels
  double tau = 1;     ///< weight of the uniform term
  double sigma = 10;  ///< expression similarity width, canonical px (6-12)
};

/// Paper eq. 3 blend: photos (CV_32FC3, same size, aligned on the grid) with their
/// fiducials; target: the fiducials of the expression to synthesise. Per level l and pixel,
/// W^i = (exp(-|F^T - F^i|^2 / 2 sigma^2) + tau l^-beta) (L^i)^alpha, normalised over i,
/// where L^i is |Laplacian| of photo i at that level's resolution (l = 0 gives the uniform
/// term infinite weight: the coarsest level is a plain average). Returns the collapsed blend.
cv::Mat blend_multiscale(const std::vector<cv::Mat>& photos,
                         const std::vector<std::vector<cv::Point2f>>& fiducials,
                         const std::vector<cv::Point2f>& target, int levels,
                         const ExpressionWeightParams& params);

}  // namespace persona
