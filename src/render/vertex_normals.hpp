// Per-vertex normals of a triangle mesh, for shading it (`--mode mesh`).
#pragma once

#include <vector>

#include <opencv2/core.hpp>

namespace persona {

/// Unit normals, the area-weighted mean of the adjacent faces' (counter-clockwise triangles
/// face their normal); (0, 0, 1) for a vertex on no triangle of non-zero area.
std::vector<cv::Point3f> vertex_normals(const std::vector<cv::Point3f>& vertices,
                                        const std::vector<cv::Vec3i>& triangles);

}  // namespace persona
