// A face's skin colour in CIELAB, robustly: the median and spread (median absolute deviation)
// of its pixels, which are mostly skin (eyes, brows and lips are a minority), so hair, beards,
// glasses, background and deep shadow fall outside it.
#pragma once

#include <opencv2/core.hpp>

namespace persona {

struct SkinColour {
  cv::Vec3f centre{0, 0, 0};  ///< median L, a, b
  cv::Vec3f spread{0, 0, 0};  ///< how far from it skin may be, per channel

  /// The skin of `lab` (CV_32FC3, L 0-100, from BGR scaled to 0-1) where `mask` is set, every
  /// `step`-th pixel each way. The bound is 3 scaled MADs plus a floor (10 in L, where shading
  /// varies most, 3 in a and b); spread 0 (nothing is skin) when the mask is empty.
  static SkinColour of(const cv::Mat3f& lab, const cv::Mat1b& mask, int step = 1);

  bool contains(const cv::Vec3f& lab) const {
    for (int k = 0; k < 3; ++k)
      if (!(std::abs(lab[k] - centre[k]) <= spread[k])) return false;
    return true;
  }
};

/// BGR, 0-255 (CV_8UC3 or CV_32FC3), to CIELAB float (L 0-100), into `lab`.
void to_lab(const cv::Mat& bgr, cv::Mat3f& lab);
inline cv::Mat3f to_lab(const cv::Mat& bgr) {
  cv::Mat3f lab;
  to_lab(bgr, lab);
  return lab;
}
/// CIELAB float back to BGR float, 0-255, into `bgr`.
void bgr_of_lab(const cv::Mat3f& lab, cv::Mat3f& bgr);

}  // namespace persona
