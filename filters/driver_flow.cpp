#include "filters/driver_flow.hpp"

namespace persona {

DriverFlowStage::DriverFlowStage(const PersonaModel& driver, const DriverFlowParams& params)
    : flow_(driver, params) {}

void DriverFlowStage::process(FrameRecord& frame) {
  if (!frame.pose || frame.landmarks.empty()) {
    frame.driver_delta.release();
    return;
  }
  frame.driver_delta =
      flow_.process(frame.image, frame.landmarks, *frame.pose, frame.camera).delta.clone();
}

}  // namespace persona
