// mesh: the deformed puppet mesh, shaded under a simple light, rendered with the driver's
// pose and camera over the driver's frame (issue 4's view until the textured renderer
// lands). A frame without a face follows the no-face policy (filters/no_face.hpp).
#pragma once

#include "face/grid_mesh.hpp"
#include "filters/no_face.hpp"
#include "filters/stage.hpp"
#include "model/persona_model.hpp"
#include "render/rasterizer.hpp"

namespace persona {

class MeshRenderStage : public Stage {
 public:
  /// The puppet is placed on the driver's face by the rigid motion that best maps its 3-D
  /// fiducials onto the driver's: the head pose is the driver's, feature on feature.
  MeshRenderStage(const PersonaModel& puppet, const PersonaModel& driver,
                  const NoFaceParams& no_face);
  std::string name() const override { return "render"; }
  bool serial() const override { return true; }  // one rasterizer, and "hold" needs order
  FrameFormat configure(const FrameFormat& input) override;
  void process(FrameRecord& frame) override;

 private:
  const PersonaModel& puppet_;
  GridMesh mesh_;
  cv::Mat3f base_;  // the puppet's mean mesh as grid points (cm)
  Pose to_driver_;  // puppet model frame -> driver model frame
  std::vector<cv::Point3f> vertices_, normals_;
  Rasterizer raster_;
  HeldFace held_;
};

/// The rigid motion from the puppet's model frame to the driver's (their 3-D fiducials).
Pose puppet_to_driver(const PersonaModel& puppet, const PersonaModel& driver);

/// Unit normals of a mesh given as a grid of points (cm), from the cross product of the
/// central differences; used for deformed meshes.
cv::Mat3f grid_point_normals(const cv::Mat3f& points);

}  // namespace persona
