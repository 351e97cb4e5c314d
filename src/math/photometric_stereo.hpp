// Uncalibrated photometric stereo on the rank-4 subspace of an aligned photo collection
// ([14]; DESIGN §3.5): M ~ L S with S = albedo * [1, nx, ny, nz], the 4 x 4 ambiguity
// resolved against prior (template) normals by least squares (the normal rows by the
// rho-weighted angle to the prior, the ambient row to rho; see the .cpp).
#pragma once

#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

namespace persona {

struct PhotometricStereoParams {
  /// Gray level below which an observation is shadow, and above which a highlight: such
  /// entries are left out (weight 0) of a weighted rank-4 fit (alternating least squares);
  /// mask pixels with fewer than 6 usable observations keep the prior normal.
  double min_intensity = 12;
  double max_intensity = 245;
};

struct PhotometricStereoResult {
  cv::Mat3f normals;                ///< unit normals (nx, ny, nz), +z towards the viewer
  cv::Mat1f albedo;                 ///< relative albedo
  Eigen::MatrixXf lights;           ///< n x 4: ambient, lx, ly, lz per photo
  Eigen::VectorXf singular_values;  ///< of the photo stack, largest first
  /// sigma_4 / sigma_1 of the stack: how well the lights span 3-D relative to the mean
  /// image (~0.1-0.4 for varied lights, < 0.01 for one session).
  double conditioning = 0;
};

/// images: n >= 4 gray images (0-255, CV_32F) on the canonical grid, aligned; mask: the
/// face pixels used; prior_normals: normals resolving the ambiguity (the template's).
/// Outside the mask the result holds the prior normals.
PhotometricStereoResult photometric_stereo(const std::vector<cv::Mat1f>& images,
                                           const cv::Mat1b& mask, const cv::Mat3f& prior_normals,
                                           const PhotometricStereoParams& params);

}  // namespace persona
