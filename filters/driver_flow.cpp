#include "filters/driver_flow.hpp"

namespace persona {

DriverFlowStage::DriverFlowStage(const PersonaModel& driver, const DriverFlowParams& params,
                                 const LightFitParams& light)
    : flow_(driver, params),
      driver_(driver),
      light_(light),
      albedo_(light_albedo(driver, light)),
      normals_(lighting_normals(driver.mean_depth, driver.grid, light)) {}

void DriverFlowStage::process(FrameRecord& frame) {
  // The pose stage gives only plausible poses; one from elsewhere is checked here, where the
  // face is first projected.
  if (!frame.pose || !plausible_pose(*frame.pose) || frame.landmarks.size() != 68) {
    frame.pose.reset();
    frame.driver_delta.release();
    frame.driver_fiducials.clear();
    frame.driver_light.reset();
    return;
  }
  const DriverFlow::Result& r =
      flow_.process(frame.image, frame.landmarks, *frame.pose, frame.camera);
  frame.driver_delta = r.delta;  // a new field each frame: the record may share it
  frame.driver_fiducials = r.fiducials;
  frame.driver_light.reset();
  if (albedo_.size() == r.frontal.size()) {
    if (driver_.mask.size() == r.visible.size())
      cv::bitwise_and(r.visible, driver_.mask, seen_);
    else
      r.visible.copyTo(seen_);
    frame.driver_light = estimate_light(r.frontal, seen_, albedo_, normals_, light_);
  }
}

}  // namespace persona
