// How rough a displacement field is: the mean squared 4-neighbour Laplacian of its components
// over a mask. A smooth deformation (a face's) has little; ridges and folds (a crumpled mesh)
// have much. The transfer's roughness is the puppet's displacement's over the driver's own
// translation field, frame by frame, each as a change of its own surface's shape
// (`geometry.roughness` in persona run's statistics): near 1 when the puppet moves as
// smoothly as the driver.
#pragma once

#include <opencv2/core.hpp>

#include "face/canonical.hpp"

namespace persona {

/// Mean over the pixels of `mask` whose four neighbours are in it too of |Laplacian(field)|^2
/// (field units^2 per grid px^4) over its first `components` components; NaN where there are
/// none.
double laplacian_energy(const cv::Mat3f& field, const cv::Mat1b& mask, int components = 3);

/// The Laplacian energy of a displacement of a depth-map surface (cm, the model's axes) as a
/// change of its shape: of its components along the face (x, y) and of the height of each
/// moved point off the surface (its depth less the surface's depth where it moved to). A mesh
/// sliding along its own carved surface changes no shape, though its depth follows every
/// carving; one that takes on another surface's slopes does, and the height sees it.
/// `scratch` holds the decomposed field (reused across calls: no allocation per frame). A
/// lifted flow (lift_flow, the driver's field) has no height: its shape roughness is
/// laplacian_energy(field, mask, 2).
double shape_roughness(const cv::Mat3f& displacement, const cv::Mat1f& depth,
                       const CanonicalGrid& grid, const cv::Mat1b& mask, cv::Mat3f& scratch);

}  // namespace persona
