// Orthographic z-buffered rasterization of a triangle mesh into a depth map.
#pragma once

#include <vector>

#include <opencv2/core.hpp>

namespace persona {

/// Rasterizes triangles whose vertices are given as (column, row, depth) into `depth`,
/// keeping the largest depth per pixel (nearest to a viewer at +z). Pixels no triangle
/// covers keep their value; pixel centres are at integer coordinates.
void rasterize_depth(const std::vector<cv::Point3f>& vertices,
                     const std::vector<cv::Vec3i>& triangles, cv::Mat1f& depth);

}  // namespace persona
