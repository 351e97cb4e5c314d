#include "texture/mouth_interior.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>

#include <opencv2/imgproc.hpp>

#include "face/landmarks.hpp"
#include "math/tps.hpp"

namespace persona {
namespace {

constexpr int kFirstLip = 48, kLips = 20;
// The warps are exact every this many grid px, bilinear between (math/tps.hpp).
constexpr int kTpsStep = 4;

std::vector<cv::Point2f> lips_of(const std::vector<cv::Point2f>& landmarks68) {
  return {landmarks68.begin() + kFirstLip, landmarks68.begin() + kFirstLip + kLips};
}

double gap_of_lips(const std::vector<cv::Point2f>& lips) {
  std::vector<cv::Point2f> l(kLandmarks);
  std::copy(lips.begin(), lips.end(), l.begin() + kFirstLip);
  return inner_lip_gap(l);
}

}  // namespace

MouthInterior::MouthInterior(const PersonaModel& model, const MouthInteriorParams& params)
    : params_(params) {
  if (params.photos < 1 || !(params.sigma > 0) || !(params.below_weight >= 1) ||
      !(params.smoothing >= 0 && params.smoothing < 1) || !(params.tps_lambda >= 0) ||
      params.margin_px < 0)
    throw std::invalid_argument("mouth interior: parameters out of range");
  const auto& mean = model.mean_fiducials;
  if (mean.size() != kLandmarks)
    throw std::runtime_error("mouth interior: the model has no mean fiducials");
  inter_ocular_ = inter_ocular(mean);
  for (const AlignedPhoto& p : model.photos) {
    if (p.frontal.size() != model.grid.size() || p.frontal_visible.size() != model.grid.size() ||
        p.fiducials.size() != kLandmarks)
      continue;
    Photo photo{p.frontal, {}, lips_of(p.fiducials), inner_lip_gap(p.fiducials) / inter_ocular_};
    p.frontal_visible.convertTo(photo.visible, CV_32F, 1 / 255.0);
    photos_.push_back(std::move(photo));
  }
  if (photos_.empty())
    throw std::runtime_error(
        "mouth interior: the model has no frontalized photos (models before format 2)");
  // The mouth's box on the mean: between its corners and a quarter of its width beyond, from
  // the nose's base to the chin (as far as a jaw drops).
  const std::vector<cv::Point2f> lips = lips_of(mean);
  const cv::Rect box = cv::boundingRect(lips);
  const int margin = box.width / 4;
  const cv::Point top(box.x - margin, std::min(cvFloor(mean[33].y), box.y));
  const cv::Point bottom(box.br().x + margin, std::max(cvCeil(mean[8].y), box.br().y));
  canvas_ = cv::Rect(top, bottom) & cv::Rect({0, 0}, model.grid.size());
}

MouthPatch MouthInterior::synthesize(const std::vector<cv::Point2f>& lips) {
  if (lips.size() != kLips) throw std::invalid_argument("mouth interior: not 20 lip landmarks");
  // Each photo's distance from the target's gap; the nearest's weight is 1.
  const double gap = gap_of_lips(lips) / inter_ocular_;
  const size_t n = photos_.size();
  std::vector<double> distance(n);
  for (size_t i = 0; i < n; ++i) {
    const double d = photos_[i].gap - gap;
    distance[i] = d >= 0 ? d : -params_.below_weight * d;
  }
  const double nearest = *std::min_element(distance.begin(), distance.end());
  const double s2 = 2 * params_.sigma * params_.sigma;
  const bool first = weights_.size() != n;
  if (first) weights_.assign(n, 0);
  for (size_t i = 0; i < n; ++i) {
    const double now = std::exp(-(distance[i] * distance[i] - nearest * nearest) / s2);
    weights_[i] = first ? now : params_.smoothing * weights_[i] + (1 - params_.smoothing) * now;
  }
  std::vector<size_t> order(n);
  std::iota(order.begin(), order.end(), 0);
  const size_t k = std::min(n, static_cast<size_t>(params_.photos));
  std::partial_sort(order.begin(), order.begin() + k, order.end(),
                    [&](size_t a, size_t b) { return weights_[a] > weights_[b]; });

  // The chosen photos warped onto the target's lips and blended, over the inner lips' box
  // and the margin the render reads around it (coordinates in that box).
  const cv::Rect inner = cv::boundingRect(std::vector<cv::Point2f>(lips.begin() + 12, lips.end()));
  const cv::Point margin(params_.margin_px, params_.margin_px);
  const cv::Rect box = cv::Rect(inner.tl() - margin, inner.br() + margin) & canvas_;
  cv::Mat3f out(canvas_.size());
  if (box.empty()) {
    out.setTo(cv::Scalar::all(0));
    return {out, canvas_, lips};
  }
  std::vector<cv::Point2f> target(lips);
  for (cv::Point2f& p : target) p -= cv::Point2f(box.tl());
  const TpsSystem system(target, params_.tps_lambda);
  sum_.create(box.size());
  sum_.setTo(cv::Scalar::all(0));
  weight_sum_.create(box.size());
  weight_sum_.setTo(0);
  cv::Mat3f colour;
  cv::Mat1f visible;
  for (size_t j = 0; j < k; ++j) {
    const Photo& photo = photos_[order[j]];
    const float w = static_cast<float>(weights_[order[j]]);
    if (!(w > 1e-3f)) break;
    const cv::Mat2f map = ThinPlateSpline(system, photo.lips).map(box.size(), kTpsStep);
    cv::Mat3b sampled;
    cv::remap(photo.frontal, sampled, map, cv::noArray(), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
    cv::remap(photo.visible, visible, map, cv::noArray(), cv::INTER_LINEAR, cv::BORDER_CONSTANT, 0);
    sampled.convertTo(colour, CV_32F);
    for (int y = 0; y < box.height; ++y) {
      const cv::Vec3f* c = colour[y];
      const float* v = visible[y];
      cv::Vec3f* s = sum_[y];
      float* ws = weight_sum_[y];
      for (int x = 0; x < box.width; ++x) {
        s[x] += (w * v[x]) * c[x];
        ws[x] += w * v[x];
      }
    }
  }
  const double seen = cv::sum(weight_sum_)[0];
  const cv::Scalar total = cv::sum(sum_);
  const cv::Vec3f fill =
      seen > 0 ? cv::Vec3f(total[0] / seen, total[1] / seen, total[2] / seen) : cv::Vec3f(0, 0, 0);
  // Towards that mean where less than half the nearest photo's weight saw, and beyond the
  // box.
  out.setTo(fill);
  const cv::Point at = box.tl() - canvas_.tl();
  for (int y = 0; y < box.height; ++y)
    for (int x = 0; x < box.width; ++x) {
      const float ws = weight_sum_(y, x), t = std::min(1.f, 2 * ws);
      out(at.y + y, at.x + x) = ws > 0 ? t * (sum_(y, x) / ws) + (1 - t) * fill : fill;
    }
  return {out, canvas_, lips};
}

}  // namespace persona
