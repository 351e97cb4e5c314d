// Multi-band blending (Burt and Adelson 1983, "A multiresolution spline"): a layer laid over
// an image band by band of a Laplacian pyramid, each band across the mask at that band's
// scale. Fine detail meets the image across the mask's own soft edge; coarse colour and
// shading change over a band as wide as their scale. A feathered alpha blend puts the
// layer's residual step in light and colour into a ramp a few pixels wide, which reads as an
// edge; the multi-band blend spreads it over the scale it lives at, and the border carries
// the image's own frequencies.
//
// The bands' transitions lie inside the mask, not beyond it: each level's mask is eroded
// before it is used, so pixels the mask leaves out (the frame's hair, glasses, background)
// change by a gray level at most, at any band. The layer's coarse bands therefore give way to
// the image's a little inside the mask's edge: within about 4 * 2^l pixels of it at level l.
#pragma once

#include <vector>

#include <opencv2/core.hpp>

namespace persona {

/// `layer` laid over `image` (same size) with weight `mask` (0-1): layer * a + image * (1 - a),
/// image left as it is where the mask is 0.
void alpha_blend(const cv::Mat3f& layer, const cv::Mat1f& mask, cv::Mat3b& image);

class MultibandBlend {
 public:
  /// `levels` bands below the finest; 0 is a plain alpha blend.
  explicit MultibandBlend(int levels) : levels_(levels) {}

  /// Blends `layer` (BGR 0-255, `image`'s size) into `image` with weight `mask` (0-1, same
  /// size): where the mask is 1 far from its edge the layer replaces the image, where it is 0
  /// the image is left as it was.
  void apply(const cv::Mat3f& layer, const cv::Mat1f& mask, cv::Mat3b& image);

 private:
  int levels_;
  std::vector<cv::Mat3f> bands_;     // the layer's difference from the image, its Gaussian levels
  std::vector<cv::Mat1f> masks_;     // the mask at each level, eroded
  std::vector<cv::Mat3f> expanded_;  // each level's next coarser Gaussian level, expanded
  std::vector<cv::Mat3f> sums_;      // the blend collapsed down to each level
};

}  // namespace persona
