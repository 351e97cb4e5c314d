// relight: the frame's texture shaded as the driver's light shades the puppet's deformed
// face (paper §7; src/texture/relight.hpp for the method). Serial: the light is smoothed
// over time, and forgotten at a new track. Frames without a texture or a fitted light
// keep their texture as it is.
#pragma once

#include "filters/stage.hpp"
#include "texture/relight.hpp"

namespace persona {

class RelightStage : public Stage {
 public:
  RelightStage(const PersonaModel& puppet, const RelightParams& params);
  std::string name() const override { return "relight"; }
  bool serial() const override { return true; }
  FrameFormat configure(const FrameFormat& input) override;
  void process(FrameRecord& frame) override;

 private:
  Relighting relight_;
};

}  // namespace persona
