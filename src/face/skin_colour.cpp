#include "face/skin_colour.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <vector>

#include <opencv2/imgproc.hpp>

namespace persona {
namespace {

float median_of(std::vector<float>& v) {
  const auto mid = v.begin() + static_cast<long>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

}  // namespace

SkinColour SkinColour::of(const cv::Mat3f& lab, const cv::Mat1b& mask, int step) {
  CV_Assert(lab.size() == mask.size() && step >= 1);
  std::array<std::vector<float>, 3> channels;
  for (int y = 0; y < mask.rows; y += step)
    for (int x = 0; x < mask.cols; x += step)
      if (mask(y, x))
        for (int k = 0; k < 3; ++k) channels[k].push_back(lab(y, x)[k]);
  SkinColour s;
  if (channels[0].empty()) return s;
  const std::array<float, 3> floor = {10, 3, 3};
  for (int k = 0; k < 3; ++k) {
    s.centre[k] = median_of(channels[k]);
    for (float& v : channels[k]) v = std::abs(v - s.centre[k]);
    s.spread[k] = 3 * 1.4826f * median_of(channels[k]) + floor[k];
  }
  return s;
}

void to_lab(const cv::Mat& bgr, cv::Mat3f& lab) {
  CV_Assert(bgr.type() == CV_8UC3 || bgr.type() == CV_32FC3);
  cv::Mat f;
  bgr.convertTo(f, CV_32F, 1 / 255.0);
  cv::cvtColor(f, lab, cv::COLOR_BGR2Lab);
}

void bgr_of_lab(const cv::Mat3f& lab, cv::Mat3f& bgr) {
  cv::cvtColor(lab, bgr, cv::COLOR_Lab2BGR);
  bgr *= 255;
}

}  // namespace persona
