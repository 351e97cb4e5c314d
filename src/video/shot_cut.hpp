// Shot cuts: a frame that does not continue the previous one (an edit between shots, a cut to
// black, a camera switched). Each frame is summarised by the gray histograms of a 3x3 grid of
// cells of a small thumbnail; a cut is where the cells' mean Bhattacharyya distance to the
// previous frame's jumps. Histograms of large cells barely change under motion within a shot
// (a head turn, a pan of a few cells' width), while a new shot changes most of them at once.
#pragma once

#include <array>

#include <opencv2/core.hpp>

#include "config/config.hpp"

namespace persona {

struct ShotCutParams {
  /// The cells' mean Bhattacharyya distance (0: same histograms, 1: disjoint) at and above
  /// which a frame starts a new shot; 1 never cuts.
  double min_distance = 0.3;

  /// [track] cut_distance.
  static ShotCutParams from_config(const Config& cfg);
};

class ShotCutDetector {
 public:
  explicit ShotCutDetector(const ShotCutParams& params) : params_(params) {}
  /// True when `bgr` starts a new shot (never for the first frame after reset()).
  bool next(const cv::Mat& bgr);
  /// The distance of the last frame to the one before it (0 for a first frame).
  double distance() const { return distance_; }
  /// Forgets the previous frame.
  void reset() { have_last_ = false; }

 private:
  static constexpr int kGrid = 3, kBins = 16;
  using Histograms = std::array<std::array<float, kBins>, kGrid * kGrid>;
  ShotCutParams params_;
  Histograms last_{};
  bool have_last_ = false;
  double distance_ = 0;
  cv::Mat1b gray_, thumb_;
};

}  // namespace persona
