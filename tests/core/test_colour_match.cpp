// The composite's colour match on a constructed face with known answers: a puppet's skin of
// another colour and light, with its own detail and dark eyes, over a driver lit from one side.
#include <catch2/catch.hpp>

#include <algorithm>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "eval/realism.hpp"
#include "face/skin_colour.hpp"
#include "render/colour_match.hpp"
#include "synthetic_face.hpp"

using namespace persona;

namespace {

const cv::Size kFrame(320, 240);
const cv::Rect kBox(100, 45, 120, 150);  // the face's box in the frame

struct Scene {
  cv::Mat3b frame;       // the driver
  cv::Mat3f face;        // the puppet, over kBox
  cv::Mat1f coverage;    // over kBox
  cv::Mat1b skin, eyes;  // the puppet's skin and eyes, over kBox
};

Scene scene() {
  Scene s;
  // The driver: warm skin lit from the right (0.75 to 1.2 across the frame).
  test::lit_skin(kFrame, {110, 140, 200}, 1, 0.75, 1.2).convertTo(s.frame, CV_8U);
  // The puppet: darker, cooler skin under a flat light, two dark eyes.
  s.face = test::lit_skin(kBox.size(), {80, 85, 105}, 2, 1.0, 1.0);
  s.coverage = cv::Mat1f(kBox.size(), 0.f);
  cv::ellipse(s.coverage, {60, 75}, {58, 73}, 0, 0, 360, 1.0, cv::FILLED);
  s.eyes = cv::Mat1b(kBox.size(), uchar(0));
  for (int cx : {38, 82}) cv::ellipse(s.eyes, {cx, 60}, {10, 5}, 0, 0, 360, 255, cv::FILLED);
  s.face.setTo(cv::Vec3f(30, 25, 25), s.eyes);
  s.skin = (s.coverage >= 1) & ~s.eyes;
  return s;
}

// CIEDE2000 between the local mean colours (Gaussian sigma 6 px, over the skin) of the
// matched face and of the driver under it, at every skin pixel.
std::vector<double> local_errors(const Scene& s, const cv::Mat3f& matched) {
  cv::Mat3b m8;
  matched.convertTo(m8, CV_8U);
  const cv::Mat3f lm = to_lab(m8), ld = to_lab(cv::Mat3b(s.frame(kBox)));
  cv::Mat1f w;
  s.skin.convertTo(w, CV_32F, 1 / 255.0);
  const auto local = [&](const cv::Mat3f& lab) {
    cv::Mat3f premultiplied, mean;
    cv::Mat1f weight;
    cv::Mat w3;
    cv::merge(std::vector<cv::Mat>{w, w, w}, w3);
    cv::multiply(lab, w3, premultiplied);
    cv::GaussianBlur(premultiplied, mean, {0, 0}, 6);
    cv::GaussianBlur(w, weight, {0, 0}, 6);
    cv::merge(std::vector<cv::Mat>{weight, weight, weight}, w3);
    cv::divide(mean, w3, mean);
    return mean;
  };
  const cv::Mat3f a = local(lm), b = local(ld);
  std::vector<double> e;
  for (int y = 0; y < w.rows; ++y)
    for (int x = 0; x < w.cols; ++x)
      if (s.skin(y, x)) e.push_back(eval::ciede2000(cv::Vec3d(a(y, x)), cv::Vec3d(b(y, x))));
  std::sort(e.begin(), e.end());
  return e;
}

double at_share(const std::vector<double>& sorted, double q) {
  return sorted[static_cast<size_t>(q * (sorted.size() - 1))];
}

}  // namespace

TEST_CASE("colour match: the local field takes a cast face to the driver's skin and light",
          "[render][colour]") {
  const Scene s = scene();
  const auto matched = [&](ColourMode mode) {
    ColourMatchParams p;
    p.mode = mode;
    p.smoothing = 0;
    ColourMatch match(p);
    cv::Mat3f face = s.face.clone();
    match.apply(s.frame, kBox, s.coverage, face);
    return face;
  };
  const cv::Mat3f local = matched(ColourMode::local), gain = matched(ColourMode::gain);
  const auto e_local = local_errors(s, local), e_gain = local_errors(s, gain),
             e_raw = local_errors(s, s.face);
  INFO("CIEDE2000 median / 95 %: raw "
       << at_share(e_raw, 0.5) << " / " << at_share(e_raw, 0.95) << ", gain "
       << at_share(e_gain, 0.5) << " / " << at_share(e_gain, 0.95) << ", local "
       << at_share(e_local, 0.5) << " / " << at_share(e_local, 0.95));
  // Within 2 CIEDE2000 units (issue 17) of the driver's skin at 95 % of the face's skin (measured
  // 0.50; the one gain: 4.5), side lighting
  // included; one gain for the face cannot follow the light across it.
  CHECK(at_share(e_raw, 0.5) > 20);
  CHECK(at_share(e_local, 0.95) < 2);
  CHECK(at_share(e_gain, 0.95) > 2 * at_share(e_local, 0.95));

  // The puppet's detail stays (its fine structure correlates with the original's), and its
  // eyes stay dark: a colour match, not a repaint.
  const auto detail = [](const cv::Mat3f& img, const cv::Mat1b& where) {
    cv::Mat1f gray, blur;
    cv::cvtColor(img, gray, cv::COLOR_BGR2GRAY);
    cv::GaussianBlur(gray, blur, {0, 0}, 2);
    cv::Mat1f d = gray - blur;
    std::vector<float> v;
    for (int y = 0; y < d.rows; ++y)
      for (int x = 0; x < d.cols; ++x)
        if (where(y, x)) v.push_back(d(y, x));
    return v;
  };
  cv::Mat1b inner;
  cv::erode(s.skin, inner, cv::getStructuringElement(cv::MORPH_ELLIPSE, {9, 9}));
  const auto d0 = detail(s.face, inner), d1 = detail(local, inner);
  double sxy = 0, sxx = 0, syy = 0;
  for (size_t i = 0; i < d0.size(); ++i)
    sxy += d0[i] * d1[i], sxx += d0[i] * d0[i], syy += d1[i] * d1[i];
  CHECK(sxy / std::sqrt(sxx * syy) > 0.95);
  cv::Mat3b local8;
  local.convertTo(local8, CV_8U);
  const cv::Mat3f lab = to_lab(local8);
  CHECK(cv::mean(lab, s.eyes)[0] < cv::mean(lab, s.skin)[0] - 20);
}

TEST_CASE("colour match: every mode follows the light over time, and starts afresh",
          "[render][colour]") {
  const Scene s = scene();
  for (const ColourMode mode : {ColourMode::gain, ColourMode::rct, ColourMode::local}) {
    ColourMatchParams p;
    p.mode = mode;
    p.smoothing = 0.8;
    ColourMatch match(p);
    // Two frames under the driver's light, then one 30 % darker: the match moves a fifth of
    // the way at once; after a reset, all the way.
    const auto mean_of = [&](const cv::Mat3b& frame) {
      cv::Mat3f face = s.face.clone();
      match.apply(frame, kBox, s.coverage, face);
      return cv::mean(face, s.skin)[2];
    };
    const double bright = mean_of(s.frame);
    CHECK(mean_of(s.frame) == Approx(bright).epsilon(1e-4));
    cv::Mat3b darker;
    s.frame.convertTo(darker, CV_8U, 0.7);
    const double moved = mean_of(darker);
    match.reset();
    const double fresh = mean_of(darker);
    INFO("mode " << int(mode) << ": bright " << bright << ", one frame on " << moved << ", fresh "
                 << fresh);
    CHECK(fresh == Approx(0.7 * bright).epsilon(0.05));
    CHECK((bright - moved) == Approx(0.2 * (bright - fresh)).epsilon(0.1));
  }
}

TEST_CASE("colour match: a face at the frame's corner, its ring cut off, is matched too",
          "[render][colour]") {
  // The frame ends at the box's right and bottom edges: the ring is there only on two sides,
  // and the working grid's cells overhang the frame.
  Scene s = scene();
  s.frame = s.frame(cv::Rect({0, 0}, kBox.br())).clone();
  for (const ColourMode mode : {ColourMode::gain, ColourMode::rct, ColourMode::local}) {
    ColourMatchParams p;
    p.mode = mode;
    ColourMatch match(p);
    cv::Mat3f face = s.face.clone();
    match.apply(s.frame, kBox, s.coverage, face);
    CHECK(match.driver_skin().size() == kBox.size());
    if (mode != ColourMode::local) continue;
    const auto e = local_errors(s, face);
    INFO("CIEDE2000 95 %: " << at_share(e, 0.95));
    CHECK(at_share(e, 0.95) < 2);
  }
}

TEST_CASE("colour match: a dark puppet's sheen under a pale driver stays a tinted highlight",
          "[render][colour]") {
  // The puppet's dark skin with a sheen (1.6 times as bright) on the forehead, the driver's
  // pale skin under a flat light: the match more than doubles the skin's luma. A gain would
  // clip the sheen to white in every channel; the local transfer rolls it off below white,
  // with the skin's hue, still brighter than the skin around it.
  Scene s = scene();
  test::lit_skin(kFrame, {190, 205, 235}, 1, 1.0, 1.0).convertTo(s.frame, CV_8U);
  cv::Mat1b sheen(kBox.size(), uchar(0));
  cv::ellipse(sheen, {60, 30}, {18, 8}, 0, 0, 360, 255, cv::FILLED);
  sheen &= s.skin;
  s.face.setTo(cv::Vec3f(128, 136, 168), sheen);
  cv::Mat1b around;
  cv::dilate(sheen, around, cv::getStructuringElement(cv::MORPH_ELLIPSE, {25, 25}));
  around &= s.skin & ~sheen;
  const auto matched = [&](ColourMode mode) {
    ColourMatchParams p;
    p.mode = mode;
    ColourMatch match(p);
    cv::Mat3f face = s.face.clone();
    match.apply(s.frame, kBox, s.coverage, face);
    cv::Mat3b face8;
    face.convertTo(face8, CV_8U);
    return face8;
  };
  const auto white_share = [&](const cv::Mat3b& face) {
    int white = 0;
    for (int y = 0; y < face.rows; ++y)
      for (int x = 0; x < face.cols; ++x) {
        const cv::Vec3b c = face(y, x);
        white += sheen(y, x) && c[0] >= 250 && c[1] >= 250 && c[2] >= 250;
      }
    return double(white) / cv::countNonZero(sheen);
  };
  const cv::Mat3b local = matched(ColourMode::local), gain = matched(ColourMode::gain);
  const cv::Mat3f lab = to_lab(local);
  const cv::Scalar at_sheen = cv::mean(lab, sheen), at_skin = cv::mean(lab, around);
  const double chroma_sheen = std::hypot(at_sheen[1], at_sheen[2]),
               chroma_skin = std::hypot(at_skin[1], at_skin[2]);
  INFO("white: local " << white_share(local) << ", gain " << white_share(gain) << "; L sheen "
                       << at_sheen[0] << " skin " << at_skin[0] << "; chroma sheen " << chroma_sheen
                       << " skin " << chroma_skin);
  CHECK(white_share(gain) > 0.9);
  CHECK(white_share(local) < 0.05);
  CHECK(at_sheen[0] > at_skin[0] + 3);
  CHECK(chroma_sheen > 0.5 * chroma_skin);
}
