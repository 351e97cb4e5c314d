// The generic 3-D face: MediaPipe's canonical face mesh (Apache-2.0) with the iBUG-68
// landmark -> vertex map. Units are centimetres; +x is the subject's left (image right
// in a frontal photo), +y up, +z towards the camera.
#pragma once

#include <array>
#include <filesystem>
#include <vector>

#include <opencv2/core.hpp>

#include "face/landmarks.hpp"

namespace persona {

struct FaceTemplate {
  std::vector<cv::Point3f> vertices;  ///< cm
  std::vector<cv::Vec3i> triangles;   ///< vertex indices, counter-clockwise seen from +z
  std::array<int, kLandmarks> landmark_vertex{};  ///< iBUG index -> vertex index
};

/// Loads `dir/canonical_face_model.obj` and `dir/ibug68_to_mediapipe468.txt`.
/// Throws std::runtime_error naming the file and line for anything malformed.
FaceTemplate load_face_template(const std::filesystem::path& dir);

}  // namespace persona
