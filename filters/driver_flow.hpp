// driver_flow: the driver's 3-D translation field in each frame (DESIGN §4.4); see
// src/flow/driver_flow.hpp for the method. Frames without a face or pose get no field.
#pragma once

#include "filters/stage.hpp"
#include "flow/driver_flow.hpp"

namespace persona {

class DriverFlowStage : public Stage {
 public:
  DriverFlowStage(const PersonaModel& driver, const DriverFlowParams& params);
  std::string name() const override { return "driver_flow"; }
  // One DIS instance and its scratch: frames go through one at a time.
  bool serial() const override { return true; }
  FrameFormat configure(const FrameFormat& input) override { return input; }
  void process(FrameRecord& frame) override;

 private:
  DriverFlow flow_;
};

}  // namespace persona
