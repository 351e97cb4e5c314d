#include "filters/driver_flow.hpp"

namespace persona {

DriverFlowStage::DriverFlowStage(const PersonaModel& driver, const DriverFlowParams& params)
    : flow_(driver, params) {}

void DriverFlowStage::process(FrameRecord& frame) {
  if (!frame.pose || frame.landmarks.empty()) {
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
