// Landmarks of the puppet's mean carried by the transfer's displacement: where the deformed
// mesh puts them, on the grid. The mouth interior is made for the lips so moved, and the
// run's geometry.mouth_gain compares their opening with the driver's.
#pragma once

#include <vector>

#include <opencv2/core.hpp>

#include "face/canonical.hpp"

namespace persona {

/// Each of `landmarks` (grid px) moved by `displacement` (cm, at grid pixels; its x and y,
/// model y up) at its nearest grid pixel.
std::vector<cv::Point2f> moved_landmarks(const std::vector<cv::Point2f>& landmarks,
                                         const cv::Mat3f& displacement, const CanonicalGrid& grid);

}  // namespace persona
