#include "filters/texture.hpp"

#include "face/landmarks.hpp"

namespace persona {

TextureStage::TextureStage(const PersonaModel& puppet, const PersonaModel& driver,
                           const TextureParams& params)
    : texture_(puppet, params) {
  for (int i : kFiducialIndices) {
    puppet_mean_.push_back(puppet.mean_fiducials[i]);
    driver_mean_.push_back(driver.mean_fiducials[i]);
  }
}

FrameFormat TextureStage::configure(const FrameFormat& input) {
  texture_.reset();
  return input;
}

void TextureStage::process(FrameRecord& frame) {
  if (frame.driver_fiducials.size() != driver_mean_.size()) {
    frame.texture.release();
    texture_.reset();
    return;
  }
  const auto target = target_fiducials(puppet_mean_, frame.driver_fiducials, driver_mean_);
  frame.texture = texture_.synthesize(target).clone();  // the stage's buffer is reused
}

}  // namespace persona
