// The lips as a region of the canonical grid: the outer-lip polygon of 68 landmarks.
#pragma once

#include <vector>

#include <opencv2/core.hpp>

namespace persona {

/// The outer-lip polygon (iBUG 48-59) of 68 grid landmarks, filled on a grid of `size` (255
/// inside) and grown by `grow_px` grid px (an elliptical dilation; 0: the polygon alone).
cv::Mat1b outer_lip_mask(const std::vector<cv::Point2f>& landmarks68, cv::Size size, int grow_px);

}  // namespace persona
