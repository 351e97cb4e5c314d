#include "filters/pose.hpp"

#include <cmath>

#include "face/landmarks.hpp"

namespace persona {

PoseParams PoseParams::from_config(const Config& cfg) {
  PoseParams p;
  p.focal_factor = cfg.real("frontalize.focal_factor", 0.2, 10.0);
  p.focal_px = cfg.real("pose.focal_px", 0.0, 1e6);
  p.max_angle_deg = cfg.real("detect.max_angle_deg", 0.0, 90.0);
  return p;
}

PoseStage::PoseStage(const PersonaModel& driver, const PoseParams& params) : params_(params) {
  const auto lifted = lift(driver.mean_fiducials, driver.mean_depth, driver.grid);
  for (int i : kFiducialIndices) model_.push_back(lifted[i]);
}

FrameFormat PoseStage::configure(const FrameFormat& input) {
  frame_size_ = {input.width, input.height};
  camera_ = Camera::for_image({input.width, input.height}, params_.focal_factor);
  if (params_.focal_px > 0) camera_.focal = params_.focal_px;
  previous_.reset();
  return input;
}

void PoseStage::process(FrameRecord& frame) {
  frame.camera = camera_;
  if (frame.new_track) previous_.reset();  // another face, or the same in another shot
  std::vector<cv::Point2f> image;
  if (frame.landmarks.size() == 68)
    for (int i : kFiducialIndices) image.push_back(frame.landmarks[i]);
  // Landmarks no face can have, or a fit that ended nowhere a head can be: no face.
  const auto no_face = [&] {
    frame.landmarks.clear();
    frame.pose.reset();
    previous_.reset();
  };
  if (!plausible_image_points(image, frame_size_)) return no_face();
  previous_ = solve_pose(model_, image, camera_, previous_ ? &*previous_ : nullptr);
  if (!plausible_pose(*previous_)) return no_face();
  // The turned head's pose still warm-starts the next frame's.
  const HeadAngles a = head_angles(*previous_);
  if (std::abs(a.yaw) <= params_.max_angle_deg && std::abs(a.pitch) <= params_.max_angle_deg)
    frame.pose = previous_;
  else
    frame.pose.reset();
}

}  // namespace persona
