#include "filters/relight.hpp"

namespace persona {

RelightStage::RelightStage(const PersonaModel& puppet, const RelightParams& params)
    : relight_(puppet, params) {}

FrameFormat RelightStage::configure(const FrameFormat& input) {
  relight_.reset();
  return input;
}

void RelightStage::process(FrameRecord& frame) {
  if (frame.texture.empty() || !frame.driver_light) {
    relight_.reset();
    return;
  }
  if (frame.new_track) relight_.reset();
  cv::Mat3f out;  // a new image: the texture stage keeps writing its own
  relight_.apply(frame.texture, frame.texture_uv, *frame.driver_light, frame.puppet_displacement,
                 out);
  frame.texture = out;
}

}  // namespace persona
