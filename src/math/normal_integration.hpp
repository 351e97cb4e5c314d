// Integration of a normal field to a depth map (DESIGN §3.5): the depth z minimising
//   sum_mask nz^2 |grad z - g(n)|^2 + prior_weight * sum_mask (z - prior)^2
// (nz^2: steep rim normals give unreliable gradients and count less),
// with z = prior outside the mask (Dirichlet boundary), solved as a sparse linear system.
#pragma once

#include <opencv2/core.hpp>

#include "face/canonical.hpp"

namespace persona {

/// normals: unit normals on the grid (+z towards the viewer); mask: where they hold;
/// prior: the depth (cm) used as boundary and prior; prior_weight >= 0 (per px^2, with
/// gradients in cm per pixel). Returns depth in cm.
cv::Mat1f integrate_normals(const cv::Mat3f& normals, const cv::Mat1b& mask, const cv::Mat1f& prior,
                            double prior_weight, const CanonicalGrid& grid);

}  // namespace persona
