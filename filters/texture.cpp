#include "filters/texture.hpp"

#include <algorithm>

#include "face/landmarks.hpp"
#include "transfer/moved_landmarks.hpp"

namespace persona {
namespace {

bool has_frontal(const PersonaModel& model) {
  return std::any_of(model.photos.begin(), model.photos.end(),
                     [&](const AlignedPhoto& p) { return p.frontal.size() == model.grid.size(); });
}

}  // namespace

TextureStage::TextureStage(const PersonaModel& puppet, const PersonaModel& driver,
                           const std::vector<cv::Point2f>& rest, const TextureParams& params)
    : puppet_(puppet),
      texture_(puppet, params),
      puppet_rest_(fiducials49(rest)),
      driver_mean_(fiducials49(driver.mean_fiducials)) {
  if (params.mode == TextureMode::neutral && has_frontal(puppet))
    interior_.emplace(puppet, params.interior);
}

FrameFormat TextureStage::configure(const FrameFormat& input) {
  texture_.reset();
  if (interior_) interior_->reset();
  return input;
}

void TextureStage::add_mouth_interior(FrameRecord& frame) {
  // The puppet's mean lips where the deformation took them.
  const std::vector<cv::Point2f> mean(puppet_.mean_fiducials.begin() + 48,
                                      puppet_.mean_fiducials.end());
  frame.mouth_interior =
      interior_->synthesize(moved_landmarks(mean, frame.puppet_displacement, puppet_.grid));
}

void TextureStage::process(FrameRecord& frame) {
  if (frame.driver_fiducials.size() != driver_mean_.size()) {
    frame.texture.release();
    frame.texture_uv.release();
    frame.mouth_interior = {};
    texture_.reset();
    if (interior_) interior_->reset();
    return;
  }
  if (frame.new_track) {
    texture_.reset();
    if (interior_) interior_->reset();
  }
  const auto target = target_fiducials(puppet_rest_, frame.driver_fiducials, driver_mean_);
  // Kept while the frame holds them.
  frame.texture = texture_.synthesize(target, frame.driver_light);
  frame.texture_uv = texture_.texture_coordinates();
  if (interior_ && !frame.puppet_displacement.empty()) add_mouth_interior(frame);
}

}  // namespace persona
