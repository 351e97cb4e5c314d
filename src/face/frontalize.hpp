// Frontalization (DESIGN §3.2, [14]): the pose of a photo's face from its 49 fiducials
// against a 3-D face shape, and the warp of the photo onto the canonical grid that the
// pose and the shape's depth give, with the pixels the camera could not see masked out.
#pragma once

#include <vector>

#include <opencv2/core.hpp>

#include "config/config.hpp"
#include "face/canonical.hpp"
#include "geometry/pose.hpp"

namespace persona {

struct FrontalizeParams {
  double focal_factor = 1.2;            ///< camera focal length / longer image side
  double min_facing = 0.15;             ///< cosine between normal and view ray to be visible
  double occlusion_tolerance_cm = 0.4;  ///< depth slack of the visibility z-buffer

  static FrontalizeParams from_config(const Config& cfg);
};

/// The shape a photo is frontalized against: depth and mask on the grid, and the 3-D
/// positions of the 68 landmarks on it.
struct FrontalizationShape {
  FaceShape shape;
  cv::Mat3f normals;
  std::vector<cv::Point3f> landmarks3d;  ///< cm, 68
  std::vector<cv::Point2f> landmarks;    ///< grid positions of the same, 68
};

/// The template (round one of [14]) or a person's mean shape (later rounds) as the
/// frontalization shape; landmarks are lifted from their grid positions onto the depth.
FrontalizationShape frontalization_shape(const FaceShape& shape,
                                         const std::vector<cv::Point2f>& grid_landmarks,
                                         const CanonicalGrid& grid);

struct Frontalization {
  Pose pose;
  Camera camera;
  cv::Mat2f map;                       ///< grid pixel -> photo pixel, for cv::remap
  cv::Mat1b visible;                   ///< 255 where the photo saw that grid pixel
  std::vector<cv::Point2f> fiducials;  ///< the photo's 68 landmarks moved onto the grid
  double fit_error = 0;  ///< RMS reprojection of the 49 fiducials / inter-ocular distance
};

/// The frontal warp of a photo taken by `camera` at `pose`: the map grid -> photo pixel through
/// the shape's depth, and the visibility of each grid pixel (facing the camera, not hidden
/// behind another part of the face, inside the photo). `simd`: eight points at a time where
/// the CPU has AVX2 (off: the generic loop, for tests; the two agree to the bit).
void frontal_map(const Pose& pose, const Camera& camera, cv::Size image_size,
                 const FrontalizationShape& shape, const CanonicalGrid& grid,
                 const FrontalizeParams& params, cv::Mat2f& map, cv::Mat1b& visible,
                 bool simd = true);

/// Frontalizes a photo of `image_size` (the camera is derived from it; the photo may be
/// cropped later, the map is in full-photo pixels) with its 68 landmarks.
Frontalization frontalize(const std::vector<cv::Point2f>& landmarks, cv::Size image_size,
                          const FrontalizationShape& shape, const CanonicalGrid& grid,
                          const FrontalizeParams& params);

/// Moves image points onto the grid through a grid -> image map: the grid position p with
/// map(p) = point, by Gauss-Newton from `start`. Used for the fiducials.
cv::Point2f invert_map(const cv::Mat2f& map, cv::Point2f point, cv::Point2f start);

}  // namespace persona
