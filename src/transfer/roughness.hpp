// How rough a displacement field is: the mean squared 4-neighbour Laplacian of its three
// components over a mask. A smooth deformation (a face's) has little; ridges and folds (a
// crumpled mesh) have much. The transfer's roughness is the puppet's displacement's over the
// driver's own translation field, frame by frame (`geometry.roughness` in persona run's
// statistics): near 1 when the puppet moves as smoothly as the driver.
#pragma once

#include <opencv2/core.hpp>

namespace persona {

/// Mean over the pixels of `mask` whose four neighbours are in it too of |Laplacian(field)|^2
/// (field units^2 per grid px^4); NaN where there are none.
double laplacian_energy(const cv::Mat3f& field, const cv::Mat1b& mask);

}  // namespace persona
