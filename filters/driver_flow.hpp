// driver_flow: the driver's 3-D translation field in each frame (DESIGN §4.4); see
// src/flow/driver_flow.hpp for the method. Frames without a face or pose get no field. It
// also fits the frame's light to the frontalized face (texture/lighting.hpp), for the
// texture's light similarity and the relighting.
#pragma once

#include "filters/stage.hpp"
#include "flow/driver_flow.hpp"
#include "texture/lighting.hpp"

namespace persona {

class DriverFlowStage : public Stage {
 public:
  DriverFlowStage(const PersonaModel& driver, const DriverFlowParams& params,
                  const LightFitParams& light);
  std::string name() const override { return "driver_flow"; }
  // One DIS instance and its scratch: frames go through one at a time.
  bool serial() const override { return true; }
  FrameFormat configure(const FrameFormat& input) override { return input; }
  void process(FrameRecord& frame) override;

 private:
  DriverFlow flow_;
  const PersonaModel& driver_;
  LightFitParams light_;
  cv::Mat1f albedo_;   // the driver's, for its light
  cv::Mat3f normals_;  // of its mean shape
  cv::Mat1b seen_;     // scratch: visible face pixels
};

}  // namespace persona
