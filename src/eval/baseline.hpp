// The paper's baseline 1 (§6, "a single average texture"): the puppet's one average
// texture, warped by a smooth thin-plate spline from its mean fiducials to a target face's.
// Self-reenactment measures persona's margin over it in the same run.
#pragma once

#include <vector>

#include <opencv2/core.hpp>

namespace persona::eval {

/// The average texture (on the grid, at the mean fiducials) warped so its fiducials land
/// on `target` (68 grid landmarks); eq. 1 smoothing `lambda` (tps.lambda).
cv::Mat3b baseline_texture(const cv::Mat3b& average, const std::vector<cv::Point2f>& mean68,
                           const std::vector<cv::Point2f>& target68, double lambda);

}  // namespace persona::eval
