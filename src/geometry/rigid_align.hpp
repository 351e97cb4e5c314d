// The rigid motion that best maps one 3-D point set onto another (Kabsch / Umeyama without
// scale): used to place the puppet's face where the driver's is, feature on feature.
#pragma once

#include <vector>

#include <opencv2/core.hpp>

#include "geometry/pose.hpp"

namespace persona {

/// R, t minimising sum |R from_i + t - to_i|^2 (a proper rotation). Throws
/// std::invalid_argument for fewer than 3 points or mismatched sizes.
Pose rigid_align(const std::vector<cv::Point3f>& from, const std::vector<cv::Point3f>& to);

/// The composition a then b: X -> b(a(X)).
Pose compose(const Pose& a, const Pose& b);

}  // namespace persona
