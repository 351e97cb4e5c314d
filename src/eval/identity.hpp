// Who a face looks like: a two-class face recogniser (OpenCV contrib's LBPH) trained on
// canonical-grid textures of the puppet and of the driver. Canonical faces are already
// aligned, so the recogniser compares like parts of like faces.
#pragma once

#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/face.hpp>

#include "config/config.hpp"

namespace persona::eval {

struct IdentityParams {
  int width = 80;      ///< width of the face crop the recogniser sees (height follows)
  int radius = 1;      ///< LBP radius
  int neighbours = 8;  ///< LBP sampling points
  int cells = 8;       ///< LBP histogram cells per side

  static IdentityParams from_config(const Config& cfg);
};

/// A canonical texture made ready for the recogniser: gray, the face mask's bounding box,
/// pixels the camera did not see (or outside the mask) filled with the visible mean,
/// scaled to params.width and histogram-equalised (lighting matters less than who it is).
cv::Mat1b identity_image(const cv::Mat3b& texture, const cv::Mat1b& visible,
                         const cv::Mat1b& face_mask, const IdentityParams& params);

/// Distances of a face to the nearest training face of each class (LBPH chi-square);
/// margin = driver - puppet, positive when the face is nearer the puppet.
struct IdentityScore {
  double puppet = 0, driver = 0;
  double margin() const { return driver - puppet; }
  bool nearer_puppet() const { return puppet < driver; }
};

class IdentityRecogniser {
 public:
  /// Trains on identity_image()s of each class. Throws std::invalid_argument when a class
  /// is empty.
  IdentityRecogniser(const std::vector<cv::Mat1b>& puppet, const std::vector<cv::Mat1b>& driver,
                     const IdentityParams& params);
  IdentityScore score(const cv::Mat1b& image) const;

 private:
  cv::Ptr<cv::face::LBPHFaceRecognizer> lbph_;
};

}  // namespace persona::eval
