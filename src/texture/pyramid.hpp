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

/// exp(-|F^T - F^i|^2 / 2 sigma^2) per photo, |.|^2 summed over the fiducials (eq. 2-3).
std::vector<double> expression_similarity(const std::vector<std::vector<cv::Point2f>>& fiducials,
                                          const std::vector<cv::Point2f>& target, double sigma);

/// What blending needs from each photo, computed once per collection (texture bank): its
/// Laplacian pyramid and, per level, its detail confidence L^i (|band| averaged over the
/// channels, lightly smoothed so that zero crossings of the band do not drop a photo).
struct BlendBank {
  std::vector<std::vector<cv::Mat>> pyramids;     ///< [photo][level], CV_32FCn
  std::vector<std::vector<cv::Mat1f>> responses;  ///< [photo][level]; empty at level 0
  int levels = 0;
};

/// photos: CV_32FC1/C3, one size. Throws std::invalid_argument for none, mixed sizes/types.
BlendBank make_blend_bank(const std::vector<cv::Mat>& photos, int levels);

/// The eq. 3 weights of one level, normalised over the photos (sum 1 at every pixel):
/// W^i = (s_i + tau l^-beta) (L^i)^alpha, s = expression_similarity(...); level 0 is the
/// uniform 1/n (l^-beta = infinity). Where all W^i vanish, the uniform term alone.
std::vector<cv::Mat1f> level_weights(const BlendBank& bank, int level,
                                     const std::vector<double>& similarity,
                                     const ExpressionWeightParams& params);

/// The multi-scale blend of a bank: each level averaged with level_weights, then collapsed.
cv::Mat blend_multiscale(const BlendBank& bank, const std::vector<double>& similarity,
                         const ExpressionWeightParams& params);

/// Paper eq. 3 blend: photos (CV_32FC3, same size, aligned on the grid) with their
/// fiducials; target: the fiducials of the expression to synthesise. Per level l and pixel,
/// W^i = (exp(-|F^T - F^i|^2 / 2 sigma^2) + tau l^-beta) (L^i)^alpha, normalised over i,
/// where L^i is |Laplacian| of photo i at that level's resolution (l = 0 gives the uniform
/// term infinite weight: the coarsest level is a plain average). Returns the collapsed blend.
cv::Mat blend_multiscale(const std::vector<cv::Mat>& photos,
                         const std::vector<std::vector<cv::Point2f>>& fiducials,
                         const std::vector<cv::Point2f>& target, int levels,
                         const ExpressionWeightParams& params);

/// Paper eq. 2, single scale, for comparison (fig. 7b): W^i = similarity_i (L^i)^alpha with
/// L^i the |Laplacian| of the full-resolution photo, normalised over i.
cv::Mat blend_single_scale(const std::vector<cv::Mat>& photos,
                           const std::vector<std::vector<cv::Point2f>>& fiducials,
                           const std::vector<cv::Point2f>& target,
                           const ExpressionWeightParams& params);

}  // namespace persona
