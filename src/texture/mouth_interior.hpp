// The mouth interior for the neutral texture: teeth, tongue and the dark of the mouth from
// the collection's photos whose mouths open that far. The neutral texture lies on the mean
// shape, whose lips are closed, so it has no interior to show when the deformed mesh parts
// the lips. Each photo's frontalized image (in the frame of its own landmarks) shows its
// mouth as it was; warped by the smooth TPS from the target's 20 lip landmarks (48-67) to
// the photo's, the photo's inner lips land on the target's and its interior fills the gap.
// The photos are those whose inner-lip gap is nearest the target's, a photo that opened
// less counting `below_weight` times as far (its lips, stretched over the gap, are the smear
// this replaces), blended by a Gaussian of that distance and by what each saw; the weights
// are smoothed over time as eq. 3's are.
#pragma once

#include <vector>

#include <opencv2/core.hpp>

#include "model/persona_model.hpp"

namespace persona {

/// One frame's mouth interior.
struct MouthPatch {
  cv::Mat3f colour;               ///< BGR 0-255 over `canvas`; empty: none
  cv::Rect canvas;                ///< where on the grid
  std::vector<cv::Point2f> lips;  ///< the lip landmarks 48-67 it was made for, on the grid
};

struct MouthInteriorParams {
  int photos = 8;           ///< photos blended per frame
  double sigma = 0.02;      ///< width of the gap similarity, inter-ocular distances
  double below_weight = 3;  ///< how much further a photo that opened less counts
  double smoothing = 0.6;   ///< share of the previous frame's weights kept
  double tps_lambda = 10;   ///< the warps' smoothing (eq. 1), grid px^2
  /// Grid px around the target's inner lips where the interior is made (beyond: the mean of
  /// what the photos saw); whatever samples it must stay within (the render's mesh).
  int margin_px = 8;
};

class MouthInterior {
 public:
  /// The canvas: the mouth's box on `model`'s grid (its mean lips, as far down as the chin
  /// and up to the nose). Throws std::runtime_error for a model without frontalized photos
  /// and std::invalid_argument for parameters out of range.
  MouthInterior(const PersonaModel& model, const MouthInteriorParams& params);

  /// Where on the grid synthesize()'s images lie.
  const cv::Rect& canvas() const { return canvas_; }
  /// Forget the last frames' weights (a new shot).
  void reset() { weights_.clear(); }

  /// The interior for a mouth whose lip landmarks 48-67 (20, in order) are at `lips` on the
  /// grid, over canvas(); where no chosen photo saw, their mean over what they saw. A new
  /// image each call.
  MouthPatch synthesize(const std::vector<cv::Point2f>& lips);

 private:
  struct Photo {
    cv::Mat3b frontal;
    cv::Mat1f visible;              // 0-1
    std::vector<cv::Point2f> lips;  // its 20 lip landmarks, in `frontal`'s frame
    double gap = 0;                 // inner-lip gap, inter-ocular distances
  };
  MouthInteriorParams params_;
  cv::Rect canvas_;
  double inter_ocular_ = 1;  // the model's mean, grid px
  std::vector<Photo> photos_;
  std::vector<double> weights_;  // per photo, smoothed
  cv::Mat3f sum_;
  cv::Mat1f weight_sum_;
};

}  // namespace persona
