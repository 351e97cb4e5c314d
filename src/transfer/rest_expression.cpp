#include "transfer/rest_expression.hpp"

#include <cassert>
#include <cmath>

#include "face/landmarks.hpp"
#include "math/tps.hpp"

namespace persona {

RestParams RestParams::from_config(const Config& cfg) {
  RestParams p;
  p.match_mouth = cfg.choice("transfer.rest_mouth", {"driver", "mean"}) == "driver";
  p.min_spread = cfg.real("transfer.rest_min_spread", 0.0, 1.0);
  p.tps_lambda = cfg.real("tps.lambda", 0.0, 1e9);
  return p;
}

double mouth_gap_px(const std::vector<cv::Point2f>& l) {
  assert(l.size() == kLandmarks);
  return ((l[67].y - l[61].y) + (l[66].y - l[62].y) + (l[65].y - l[63].y)) / 3.0;
}

std::vector<cv::Point2f> rest_fiducials(const PersonaModel& puppet, const PersonaModel& driver,
                                        const RestParams& params) {
  std::vector<cv::Point2f> rest = puppet.mean_fiducials;
  const size_t n = puppet.photos.size();
  if (!params.match_mouth || n < 2 || driver.mean_fiducials.size() != kLandmarks) return rest;

  // The mode: each landmark's least-squares slope on the gap over the photos (grid px per
  // px of gap). The gap is linear in the landmarks, so the mode opens the gap by exactly 1.
  std::vector<double> gap(n);
  double mean_gap = 0;
  std::vector<cv::Point2d> mean(kLandmarks, {0, 0});
  for (size_t i = 0; i < n; ++i) {
    gap[i] = mouth_gap_px(puppet.photos[i].fiducials);
    mean_gap += gap[i] / n;
    for (int k = 0; k < kLandmarks; ++k)
      mean[k] += cv::Point2d(puppet.photos[i].fiducials[k]) / double(n);
  }
  double var = 0;
  std::vector<cv::Point2d> mode(kLandmarks, {0, 0});
  for (size_t i = 0; i < n; ++i) {
    const double d = gap[i] - mean_gap;
    var += d * d;
    for (int k = 0; k < kLandmarks; ++k)
      mode[k] += d * (cv::Point2d(puppet.photos[i].fiducials[k]) - mean[k]);
  }
  const double iod_p = inter_ocular(mean), iod_d = inter_ocular(driver.mean_fiducials);
  if (!(iod_p > 0 && iod_d > 0) || std::sqrt(var / n) < params.min_spread * iod_p) return rest;

  // From the puppet's mean gap to the driver mean's, in each face's inter-ocular units.
  const double step = mouth_gap_px(driver.mean_fiducials) / iod_d * iod_p - mean_gap;
  for (int k = 0; k < kLandmarks; ++k) rest[k] = cv::Point2f(mean[k] + mode[k] * (step / var));
  return rest;
}

cv::Mat2f rest_offset(const PersonaModel& puppet, const std::vector<cv::Point2f>& rest,
                      double tps_lambda) {
  assert(rest.size() == puppet.mean_fiducials.size());
  double moved = 0;
  for (size_t k = 0; k < rest.size(); ++k)
    moved = std::max(moved, cv::norm(rest[k] - puppet.mean_fiducials[k]));
  if (moved < 1e-3) return {};
  // At every pixel (once per pair): the lips a few pixels apart move in opposite directions,
  // which a map bilinear between every 4th pixel misses by a quarter of a pixel.
  cv::Mat2f map = ThinPlateSpline(puppet.mean_fiducials, rest, tps_lambda).map(puppet.grid.size());
  for (int v = 0; v < map.rows; ++v)
    for (int u = 0; u < map.cols; ++u) map(v, u) -= cv::Vec2f(float(u), float(v));
  return map;
}

PuppetRest puppet_rest(const PersonaModel& puppet, const PersonaModel& driver,
                       const RestParams& params) {
  PuppetRest r;
  r.fiducials = rest_fiducials(puppet, driver, params);
  r.offset = rest_offset(puppet, r.fiducials, params.tps_lambda);
  return r;
}

}  // namespace persona
