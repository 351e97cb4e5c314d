// pose: the driver's head pose in each frame (DESIGN §4.3), by PnP of the 49 fiducials
// against the driver model's 3-D fiducials, warm-started from the previous frame. The
// camera's intrinsics come from the frame size unless the configuration gives a focal length.
// A head turned further than the model's photos may be (detect.max_angle_deg) gets no pose:
// the model has no view of it, so the frame follows run.no_face rather than a distortion.
#pragma once

#include <optional>
#include <vector>

#include "config/config.hpp"
#include "filters/stage.hpp"
#include "model/persona_model.hpp"

namespace persona {

struct PoseParams {
  double focal_factor = 1.2;  ///< focal length / longer frame side, when focal_px is 0
  double focal_px = 0;        ///< a known focal length in pixels (0: from the frame size)
  double max_angle_deg = 40;  ///< a head turned further (yaw or pitch) gets no pose

  static PoseParams from_config(const Config& cfg);
};

class PoseStage : public Stage {
 public:
  PoseStage(const PersonaModel& driver, const PoseParams& params);
  std::string name() const override { return "pose"; }
  bool serial() const override { return true; }
  FrameFormat configure(const FrameFormat& input) override;
  void process(FrameRecord& frame) override;

 private:
  PoseParams params_;
  std::vector<cv::Point3f> model_;  // the driver's 49 fiducials in 3-D, cm
  Camera camera_;
  cv::Size frame_size_;
  std::optional<Pose> previous_;
};

}  // namespace persona
