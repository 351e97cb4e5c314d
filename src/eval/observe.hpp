// What eval sees of a face in one frame: its landmarks, its pose, and its texture on the
// canonical grid. Driver, output and reference frames all go through this one path, so
// every figure compares like with like.
#pragma once

#include <optional>
#include <vector>

#include <opencv2/core.hpp>

#include "face/canonical.hpp"
#include "face/face_detector.hpp"
#include "face/frontalize.hpp"
#include "geometry/pose.hpp"

namespace persona::eval {

struct FaceObservation {
  std::vector<cv::Point2f> landmarks;  ///< 68, frame pixels
  Frontalization frontal;              ///< pose, grid map, visibility, 68 grid landmarks
  cv::Mat3b texture;                   ///< the frame warped onto the grid (empty if not asked)
};

/// Frontalizes landmarks found in a frame of `size` against `shape` (the template for
/// every video, so a shape difference between driver and puppet is not read as pose or
/// expression). With a non-empty `frame`, also warps it onto the grid.
FaceObservation observe_landmarks(const std::vector<cv::Point2f>& landmarks, cv::Size size,
                                  const cv::Mat3b& frame, const FrontalizationShape& shape,
                                  const CanonicalGrid& grid, const FrontalizeParams& params);

/// Detects the largest face in a BGR frame and observes it; nullopt when there is none.
std::optional<FaceObservation> observe_frame(FaceDetector& detector, const cv::Mat3b& frame,
                                             const FrontalizationShape& shape,
                                             const CanonicalGrid& grid,
                                             const FrontalizeParams& params);

/// A frame warped onto the grid through a grid -> frame map (cv::remap, bilinear).
cv::Mat3b warp_to_grid(const cv::Mat3b& frame, const cv::Mat2f& map);

/// The face region of a frame: the filled convex hull of the 68 landmarks.
cv::Mat1b face_region(cv::Size size, const std::vector<cv::Point2f>& landmarks);

}  // namespace persona::eval
