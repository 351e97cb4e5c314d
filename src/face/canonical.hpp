// The canonical frame (DESIGN §2): a frontal grid on which every face lives. A face's
// shape is a depth map on it, so its mesh is the grid itself: a vertex per pixel inside
// the mask at 3-D position grid.point(u, v, depth(v, u)).
#pragma once

#include <vector>

#include <opencv2/core.hpp>

#include "config/config.hpp"
#include "face/face_template.hpp"

namespace persona {

struct CanonicalGrid {
  int width = 194;        ///< grid columns
  int height = 244;       ///< grid rows
  double px_per_cm = 12;  ///< template scale on the grid
  double origin_u = 97;   ///< grid column of the template's x = 0
  double origin_v = 122;  ///< grid row of the template's y = 0

  /// Grid size and scale from [canonical]; the template face is centred on the grid.
  static CanonicalGrid from_config(const Config& cfg, const FaceTemplate& t);

  cv::Size size() const { return {width, height}; }
  cv::Point2f to_grid(const cv::Point3f& p) const {
    return {static_cast<float>(origin_u + p.x * px_per_cm),
            static_cast<float>(origin_v - p.y * px_per_cm)};
  }
  cv::Point3f point(float u, float v, float depth) const {
    return {static_cast<float>((u - origin_u) / px_per_cm),
            static_cast<float>((origin_v - v) / px_per_cm), depth};
  }
};

/// A rigid face shape on the grid.
struct FaceShape {
  cv::Mat1f depth;  ///< z in cm at each grid pixel (valid inside mask)
  cv::Mat1b mask;   ///< 255 inside the face
};

/// The template rasterized onto the grid. Outside the face oval the depth is extended
/// by its nearest value, so bilinear lookups near the boundary stay sane.
FaceShape template_shape(const FaceTemplate& t, const CanonicalGrid& grid);

/// The template's 68 landmarks on the grid.
std::vector<cv::Point2f> template_landmarks(const FaceTemplate& t, const CanonicalGrid& grid);

/// Unit surface normals of a depth map (3 channels: nx, ny, nz; +z towards the viewer).
cv::Mat3f shape_normals(const cv::Mat1f& depth, const CanonicalGrid& grid);

/// The 3-D point of every grid pixel on a shape (cm, CanonicalGrid::point): its mesh's
/// vertices as an image.
cv::Mat3f grid_points(const cv::Mat1f& depth, const CanonicalGrid& grid);

/// Bilinear depth lookup.
float sample_depth(const cv::Mat1f& depth, cv::Point2f p);

/// 3-D points of grid positions on a shape (cm).
std::vector<cv::Point3f> lift(const std::vector<cv::Point2f>& grid_points, const cv::Mat1f& depth,
                              const CanonicalGrid& grid);

}  // namespace persona
