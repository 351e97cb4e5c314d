#include "video/shot_cut.hpp"

#include <cmath>

#include <opencv2/imgproc.hpp>

namespace persona {

ShotCutParams ShotCutParams::from_config(const Config& cfg) {
  ShotCutParams p;
  p.min_distance = cfg.real("track.cut_distance", 0.0, 1.0);
  return p;
}

bool ShotCutDetector::next(const cv::Mat& bgr) {
  // 96x96 whatever the frame's shape: a cell is 32x32 px, 1024 samples for 16 bins.
  constexpr int kSide = 96, kCell = kSide / kGrid;
  if (bgr.channels() == 3)
    cv::cvtColor(bgr, gray_, cv::COLOR_BGR2GRAY);
  else
    bgr.copyTo(gray_);
  cv::resize(gray_, thumb_, {kSide, kSide}, 0, 0, cv::INTER_AREA);
  Histograms h{};
  for (int y = 0; y < kSide; ++y) {
    const uchar* row = thumb_[y];
    for (int x = 0; x < kSide; ++x) h[(y / kCell) * kGrid + x / kCell][row[x] * kBins / 256] += 1;
  }
  double sum = 0;
  for (int c = 0; c < kGrid * kGrid; ++c) {
    // Bhattacharyya distance of the normalised histograms, as cv::compareHist's.
    double bc = 0;
    for (int b = 0; b < kBins; ++b) bc += std::sqrt(double(h[c][b]) * last_[c][b]);
    sum += std::sqrt(std::max(0.0, 1 - bc / (kCell * kCell)));
  }
  const bool first = !have_last_;
  distance_ = first ? 0 : sum / (kGrid * kGrid);
  last_ = h;
  have_last_ = true;
  return !first && params_.min_distance < 1 && distance_ >= params_.min_distance;
}

}  // namespace persona
