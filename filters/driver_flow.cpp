#include "filters/driver_flow.hpp"

namespace persona {

DriverFlowStage::DriverFlowStage(const PersonaModel& driver, const DriverFlowParams& params)
    : flow_(driver, params) {}

void DriverFlowStage::process(FrameRecord& frame) {
  // The pose stage gives only plausible poses; one from elsewhere is checked here, where the
  // face is first projected.
  if (!frame.pose || !plausible_pose(*frame.pose) || frame.landmarks.size() != 68) {
    frame.pose.reset();
    frame.driver_delta.release();
    frame.driver_fiducials.clear();
    return;
  }
  const DriverFlow::Result& r =
      flow_.process(frame.image, frame.landmarks, *frame.pose, frame.camera);
  frame.driver_delta = r.delta;  // a new field each frame: the record may share it
  frame.driver_fiducials = r.fiducials;
}

}  // namespace persona
