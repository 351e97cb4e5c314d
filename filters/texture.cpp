#include "filters/texture.hpp"

#include "face/landmarks.hpp"

namespace persona {

TextureStage::TextureStage(const PersonaModel& puppet, const PersonaModel& driver,
                           const std::vector<cv::Point2f>& rest, const TextureParams& params)
    : texture_(puppet, params),
      puppet_rest_(fiducials49(rest)),
      driver_mean_(fiducials49(driver.mean_fiducials)) {}

FrameFormat TextureStage::configure(const FrameFormat& input) {
  texture_.reset();
  return input;
}

void TextureStage::process(FrameRecord& frame) {
  if (frame.driver_fiducials.size() != driver_mean_.size()) {
    frame.texture.release();
    frame.texture_uv.release();
    texture_.reset();
    return;
  }
  if (frame.new_track) texture_.reset();
  const auto target = target_fiducials(puppet_rest_, frame.driver_fiducials, driver_mean_);
  // Kept while the frame holds them.
  frame.texture = texture_.synthesize(target, frame.driver_light);
  frame.texture_uv = texture_.texture_coordinates();
}

}  // namespace persona
