#include "render/colour_match.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <stdexcept>

#include <opencv2/imgproc.hpp>

#include "face/skin_colour.hpp"

namespace persona {
namespace {

// "local" works on the face at this width (px): its field is smooth at a tenth of it, and
// the skin test per pixel needs no more.
constexpr int kWorkWidth = 96;
// The field is kept between frames on this grid over the face's box and its ring.
constexpr int kFieldSize = 48;

cv::Mat3f lab_of(const cv::Mat3f& bgr255) {
  cv::Mat3f f, out;
  bgr255.convertTo(f, CV_32F, 1 / 255.0);
  cv::cvtColor(f, out, cv::COLOR_BGR2Lab);
  return out;
}

cv::Mat3f bgr255_of(const cv::Mat3f& lab) {
  cv::Mat3f out;
  cv::cvtColor(lab, out, cv::COLOR_Lab2BGR);
  return out * 255;
}

// Normalised convolution: the weighted local mean of `values` (weights `w`), and the
// blurred weight, which says how much of the neighbourhood was measured.
void local_mean(const cv::Mat3f& values, const cv::Mat1f& w, double sigma, cv::Mat3f& mean,
                cv::Mat1f& weight) {
  cv::Mat3f premultiplied;
  cv::Mat w3;
  cv::merge(std::vector<cv::Mat>{w, w, w}, w3);
  cv::multiply(values, w3, premultiplied);
  cv::GaussianBlur(premultiplied, mean, {0, 0}, sigma);
  cv::GaussianBlur(w, weight, {0, 0}, sigma);
  cv::Mat1f safe = cv::max(weight, 1e-6f);
  cv::merge(std::vector<cv::Mat>{safe, safe, safe}, w3);
  cv::divide(mean, w3, mean);
}

}  // namespace

ColourMode ColourMatchParams::mode_of(const std::string& name) {
  if (name == "gain") return ColourMode::gain;
  if (name == "rct") return ColourMode::rct;
  if (name == "local") return ColourMode::local;
  throw std::invalid_argument("render.colour_match: not a mode (gain, rct, local): " + name);
}

void ColourMatch::smooth(cv::Mat& state, const cv::Mat& now) {
  if (!ready_ || state.size() != now.size() || state.type() != now.type())
    state = now.clone();
  else
    cv::addWeighted(state, params_.smoothing, now, 1 - params_.smoothing, 0, state);
}

void ColourMatch::apply(const cv::Mat3b& frame, const cv::Rect& box, const cv::Mat1f& coverage,
                        cv::Mat3f& colour) {
  CV_Assert(coverage.size() == box.size() && colour.size() == box.size() &&
            (box & cv::Rect(0, 0, frame.cols, frame.rows)) == box);
  // The working images are made from the face before its match.
  const Working w = prepare(frame, box, coverage, colour);
  switch (params_.mode) {
    case ColourMode::gain:
      apply_gain(frame(box), coverage, colour);
      break;
    case ColourMode::rct:
      apply_rct(frame(box), coverage, colour);
      break;
    case ColourMode::local:
      apply_local(w, box, colour);
      break;
  }
  driver_skin_over(w, skin_);
}

void ColourMatch::apply_gain(const cv::Mat3b& driver, const cv::Mat1f& coverage,
                             cv::Mat3f& colour) {
  // The puppet's mean colour over the fully covered pixels to the driver's there.
  cv::Vec3d sum_puppet(0, 0, 0);
  std::int64_t sum_driver[3] = {0, 0, 0};  // exact
  for (int y = 0; y < coverage.rows; ++y)
    for (int x = 0; x < coverage.cols; ++x)
      if (coverage(y, x) >= 1) {
        sum_puppet += cv::Vec3d(colour(y, x));
        for (int k = 0; k < 3; ++k) sum_driver[k] += driver(y, x)[k];
      }
  cv::Mat1f now(1, 3);
  for (int k = 0; k < 3; ++k)
    now(k) = sum_puppet[k] <= 0
                 ? (ready_ ? gain_.at<float>(k) : 1.f)
                 : static_cast<float>(std::clamp(double(sum_driver[k]) / sum_puppet[k], 0.5, 2.0));
  smooth(gain_, now);
  ready_ = true;
  const cv::Vec3f g(gain_.at<float>(0), gain_.at<float>(1), gain_.at<float>(2));
  colour.forEach([&](cv::Vec3f& c, const int*) { c = c.mul(g); });
}

void ColourMatch::apply_rct(const cv::Mat3b& driver, const cv::Mat1f& coverage, cv::Mat3f& colour) {
  cv::Mat3f driver_f;
  driver.convertTo(driver_f, CV_32F);
  const cv::Mat3f ld = lab_of(driver_f), lp = lab_of(colour);
  const cv::Mat1b covered = coverage >= 1;
  const SkinColour skin_d = SkinColour::of(ld, covered, 2), skin_p = SkinColour::of(lp, covered, 2);
  cv::Mat1b wd(covered.size(), uchar(0)), wp(covered.size(), uchar(0));
  for (int y = 0; y < covered.rows; ++y)
    for (int x = 0; x < covered.cols; ++x)
      if (covered(y, x)) {
        wd(y, x) = skin_d.contains(ld(y, x)) ? 255 : 0;
        wp(y, x) = skin_p.contains(lp(y, x)) ? 255 : 0;
      }
  cv::Scalar md, sd, mp, sp;
  cv::meanStdDev(ld, md, sd, wd);
  cv::meanStdDev(lp, mp, sp, wp);
  cv::Mat1f now(2, 3);
  for (int k = 0; k < 3; ++k) {
    const bool measured = cv::countNonZero(wd) > 0 && cv::countNonZero(wp) > 0 && sp[k] > 1e-3;
    now(0, k) = measured ? static_cast<float>(std::clamp(sd[k] / sp[k], 0.5, 2.0)) : 1.f;
    now(1, k) = measured ? static_cast<float>(md[k] - now(0, k) * mp[k]) : 0.f;
  }
  smooth(gain_, now);
  ready_ = true;
  const cv::Mat1f g = gain_;
  cv::Mat3f out = lp;
  out.forEach([&](cv::Vec3f& c, const int*) {
    for (int k = 0; k < 3; ++k) c[k] = g(0, k) * c[k] + g(1, k);
  });
  colour = bgr255_of(out);
}

ColourMatch::Working ColourMatch::prepare(const cv::Mat3b& frame, const cv::Rect& box,
                                          const cv::Mat1f& coverage,
                                          const cv::Mat3f& colour) const {
  Working w;
  // The box grown by the ring, where the driver's skin counts, and the scale it is read at.
  const int grow = cvRound(params_.ring * box.width);
  w.ring = cv::Rect(box.x - grow, box.y - grow, box.width + 2 * grow, box.height + 2 * grow) &
           cv::Rect(0, 0, frame.cols, frame.rows);
  w.inner = box - w.ring.tl();
  w.scale = std::min(1.0, double(kWorkWidth) / std::max(1, box.width));
  const cv::Size work(std::max(1, cvRound(w.ring.width * w.scale)),
                      std::max(1, cvRound(w.ring.height * w.scale)));
  // The puppet's colour and coverage on the ring's rectangle, then all at the working scale.
  cv::Mat3f puppet(w.ring.size(), cv::Vec3f(0, 0, 0));
  cv::Mat1f cover(w.ring.size(), 0.f);
  colour.copyTo(puppet(w.inner));
  coverage.copyTo(cover(w.inner));
  cv::Mat3f driver_f, puppet_w;
  cv::Mat1f cover_w;
  cv::Mat3b driver_w;
  cv::resize(frame(w.ring), driver_w, work, 0, 0, cv::INTER_AREA);
  cv::resize(puppet, puppet_w, work, 0, 0, cv::INTER_AREA);
  cv::resize(cover, cover_w, work, 0, 0, cv::INTER_AREA);
  driver_w.convertTo(driver_f, CV_32F);
  // Premultiplied by coverage: unmultiply where the face covers the pixel.
  for (int y = 0; y < work.height; ++y)
    for (int x = 0; x < work.width; ++x)
      if (cover_w(y, x) > 1e-3f) puppet_w(y, x) /= cover_w(y, x);
  w.driver = lab_of(driver_f);
  w.puppet = lab_of(puppet_w);
  const cv::Mat1b covered = cover_w >= 0.999f;
  w.driver_skin = SkinColour::of(w.driver, covered);
  w.puppet_skin = SkinColour::of(w.puppet, covered);
  // Weights: the driver's skin anywhere in the ring, the puppet's skin where it fully covers.
  w.wd = cv::Mat1f(work, 0.f);
  w.wp = cv::Mat1f(work, 0.f);
  for (int y = 0; y < work.height; ++y)
    for (int x = 0; x < work.width; ++x) {
      if (w.driver_skin.contains(w.driver(y, x))) w.wd(y, x) = 1;
      if (covered(y, x) && w.puppet_skin.contains(w.puppet(y, x))) w.wp(y, x) = 1;
    }
  return w;
}

void ColourMatch::apply_local(const Working& w, const cv::Rect& box, cv::Mat3f& colour) {
  const cv::Size work = w.wd.size();
  const double sigma = std::max(0.5, params_.sigma * box.width * w.scale);
  cv::Mat3f md, mp;
  cv::Mat1f nd, np;
  local_mean(w.driver, w.wd, sigma, md, nd);
  local_mean(w.puppet, w.wp, sigma, mp, np);
  // The offset where both were measured; elsewhere that of the skins' medians, so a face
  // whose surroundings show no skin still matches as a whole.
  const cv::Vec3f global = w.driver_skin.centre - w.puppet_skin.centre;
  const bool any = w.driver_skin.spread[0] > 0 && w.puppet_skin.spread[0] > 0;
  cv::Mat3f target(work);
  for (int y = 0; y < work.height; ++y)
    for (int x = 0; x < work.width; ++x) {
      const float trust = std::min(1.f, std::min(nd(y, x), np(y, x)) / 0.25f);
      const cv::Vec3f offset =
          any ? trust * (md(y, x) - mp(y, x)) + (1 - trust) * global : cv::Vec3f(0, 0, 0);
      target(y, x) = mp(y, x) + offset;
    }
  // As a smooth per-channel gain in BGR: the local mean's colour moved, the detail kept.
  const cv::Mat3f from = bgr255_of(mp), to = bgr255_of(target);
  cv::Mat3f gain(work);
  for (int y = 0; y < work.height; ++y)
    for (int x = 0; x < work.width; ++x)
      for (int k = 0; k < 3; ++k)
        gain(y, x)[k] = std::clamp(to(y, x)[k] / std::max(from(y, x)[k], 1.f), 0.25f, 4.f);
  cv::Mat3f field;
  cv::resize(gain, field, {kFieldSize, kFieldSize}, 0, 0, cv::INTER_AREA);
  smooth(field_, field);
  ready_ = true;
  cv::Mat3f full;
  cv::resize(field_, full, w.ring.size(), 0, 0, cv::INTER_LINEAR);
  colour = colour.mul(full(w.inner));
}

void ColourMatch::driver_skin_over(const Working& w, cv::Mat1f& skin) const {
  cv::Mat1f soft, full;
  cv::GaussianBlur(w.wd, soft, {0, 0}, 1.0);
  cv::resize(soft, full, w.ring.size(), 0, 0, cv::INTER_LINEAR);
  full(w.inner).copyTo(skin);
}

}  // namespace persona
