// texture: the puppet's expression-dependent texture for each frame (DESIGN §4.6; paper §5,
// eq. 2-3; src/texture/expression_texture.hpp). The target expression is the puppet's mean
// fiducials moved as the driver's moved from its mean. Serial: the weights are smoothed
// over time. Frames without the driver's fiducials get no texture and reset the smoothing.
// In the neutral mode, the mouth interior for the deformed lips comes with it
// (src/texture/mouth_interior.hpp), for models with frontalized photos.
#pragma once

#include <optional>

#include "filters/stage.hpp"
#include "texture/expression_texture.hpp"
#include "texture/mouth_interior.hpp"

namespace persona {

class TextureStage : public Stage {
 public:
  /// The targets are the driver's fiducial motion from its mean added to the puppet's
  /// `rest` (68 on its grid: transfer/rest_expression.hpp, or its mean fiducials).
  TextureStage(const PersonaModel& puppet, const PersonaModel& driver,
               const std::vector<cv::Point2f>& rest, const TextureParams& params);
  std::string name() const override { return "texture"; }
  bool serial() const override { return true; }
  FrameFormat configure(const FrameFormat& input) override;
  void process(FrameRecord& frame) override;

 private:
  /// The mouth interior for the frame's deformed lips.
  void add_mouth_interior(FrameRecord& frame);

  const PersonaModel& puppet_;
  ExpressionTexture texture_;
  std::optional<MouthInterior> interior_;
  std::vector<cv::Point2f> puppet_rest_, driver_mean_;  // the 49 fiducials of each
};

}  // namespace persona
