// Where the composite may draw the puppet's face near its outline. The rendered face's rim
// (`width` pixels in from the coverage's edge) is drawn only over the driver's skin, so the
// frame's own hair, glasses and background stay over it and the face meets them along the
// driver's outline; further in, everything is the puppet's. What the rim leaves to the frame
// must reach the face's outline: non-skin enclosed by skin (the driver's own eyes, brows,
// nostrils, lips near a narrow face's edge) is part of the driver's face, and the puppet's
// face covers it.
#pragma once

#include <opencv2/core.hpp>

namespace persona {

class SkinRim {
 public:
  /// The weight (0-1) the face may have at each pixel of `coverage` (the rendered face, 0-1),
  /// given `skin` (the driver's skin there, 0-1, same size) and the rim's `width` (px).
  const cv::Mat1f& keep(const cv::Mat1f& coverage, const cv::Mat1f& skin, float width);

 private:
  cv::Mat1f depth_, keep_;  // distance in from the coverage's edge; the result
  cv::Mat1b left_;          // what the rim leaves to the frame, flooded from the outline
};

}  // namespace persona
