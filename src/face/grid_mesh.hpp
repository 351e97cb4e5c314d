// The mesh of a face shape on the canonical grid (DESIGN §2): a vertex per grid pixel
// inside the mask, two triangles per grid quad, texture coordinates = grid coordinates.
#pragma once

#include <vector>

#include <opencv2/core.hpp>

#include "face/canonical.hpp"

namespace persona {

struct GridMesh {
  std::vector<cv::Point3f> vertices;  ///< cm
  std::vector<cv::Point2f> grid_uv;   ///< grid pixel of each vertex
  std::vector<cv::Vec3i> triangles;   ///< counter-clockwise seen from +z
  cv::Mat1i vertex_index;             ///< grid pixel -> vertex, -1 outside the mask
};

/// step > 1 keeps every step-th grid row and column (a coarser mesh over the same surface;
/// its texture coordinates still address the full grid).
GridMesh grid_mesh(const cv::Mat1f& depth, const cv::Mat1b& mask, const CanonicalGrid& grid,
                   int step = 1);

/// Lambertian shading of a depth map (light from the viewer's upper left), 0-255, for
/// looking at shapes.
cv::Mat1b shade_depth(const cv::Mat1f& depth, const cv::Mat1b& mask, const CanonicalGrid& grid);

}  // namespace persona
