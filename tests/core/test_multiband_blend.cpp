// The multi-band blend on constructed cases with known answers: a face blended into a frame of
// the same face, brighter (the step must not show at the border); a layer unlike the frame
// (nothing beyond the mask may change by more than a gray level, the layer must be kept deep
// inside it).
#include <catch2/catch.hpp>

#include <opencv2/imgproc.hpp>

#include "eval/realism.hpp"
#include "render/multiband_blend.hpp"
#include "synthetic_face.hpp"

using namespace persona;

namespace {

const cv::Size kSize(260, 300);

// Skin-like texture: a warm colour with detail (gray derivative ~2 levels a pixel, as a
// face's skin has in 640x480 video).
cv::Mat3f texture(unsigned seed) {
  return test::lit_skin(kSize, {100, 130, 180}, seed, 1, 1);
}

// The render stage's kind of mask: a face-shaped ellipse with a soft edge of `feather` px.
cv::Mat1f face_mask(int feather) {
  cv::Mat1f mask(kSize, 0.f);
  cv::ellipse(mask, {130, 150}, {100, 125}, 0, 0, 360, 1.0, cv::FILLED);
  cv::erode(mask, mask, cv::getStructuringElement(cv::MORPH_ELLIPSE, {feather + 1, feather + 1}));
  cv::GaussianBlur(mask, mask, {2 * feather + 1, 2 * feather + 1}, feather / 2.0);
  return mask;
}

// The seam figure of `persona eval` across the mask's border: output over frame.
double seam_ratio(const cv::Mat3b& frame, const cv::Mat3b& output, const cv::Mat1f& mask) {
  const cv::Mat1b region = mask > 0.5f;
  const eval::SeamEnergy e = eval::seam_energy(frame, output, region, eval::RealismParams{});
  return e.output / e.driver;
}

// The largest per-channel difference of two images at each pixel.
cv::Mat1b difference(const cv::Mat3b& a, const cv::Mat3b& b) {
  cv::Mat3b diff;
  cv::absdiff(a, b, diff);
  cv::Mat1b c[3];
  cv::split(diff, c);
  return cv::max(c[0], cv::max(c[1], c[2]));
}

}  // namespace

TEST_CASE("multi-band blend: a brighter copy of the frame leaves no step at the border") {
  cv::Mat3b frame;
  texture(1).convertTo(frame, CV_8U);
  cv::Mat3f brighter;
  frame.convertTo(brighter, CV_32F);
  brighter += cv::Scalar::all(30);
  const cv::Mat1f mask = face_mask(6);

  cv::Mat3b alpha = frame.clone(), multiband = frame.clone();
  MultibandBlend(0).apply(brighter, mask, alpha);
  MultibandBlend(3).apply(brighter, mask, multiband);
  const double alpha_ratio = seam_ratio(frame, alpha, mask);
  const double multiband_ratio = seam_ratio(frame, multiband, mask);
  INFO("seam: alpha blend " << alpha_ratio << ", multi-band " << multiband_ratio);
  CHECK(alpha_ratio > 1.5);  // the feathered ramp is a visible edge
  CHECK(multiband_ratio <= 1.2);
  // The step is still there well inside: the face is the brighter copy.
  CHECK(multiband(150, 130)[2] - frame(150, 130)[2] == Approx(30).margin(1));
}

TEST_CASE("multi-band blend: nothing beyond the mask changes, the layer is kept inside") {
  cv::Mat3b frame;
  texture(2).convertTo(frame, CV_8U);
  cv::Mat3f layer = texture(3);
  layer = cv::Scalar(240, 60, 20) - layer * 0.3;  // nothing like the frame
  const cv::Mat1f mask = face_mask(6);
  for (const int levels : {1, 2, 3}) {
    cv::Mat3b out = frame.clone();
    MultibandBlend(levels).apply(layer, mask, out);
    CAPTURE(levels);
    double spill = 0;
    cv::minMaxLoc(difference(out, frame), nullptr, &spill, nullptr, nullptr, mask <= 0.f);
    CHECK(spill <= 1);
    // Deeper in than the coarsest band's reach (4 * 2^levels px), the layer as it is.
    cv::Mat1f inside;
    cv::distanceTransform(mask >= 1.f, inside, cv::DIST_L2, 3);
    const cv::Mat1b deep = inside > 4 << levels;
    REQUIRE(cv::countNonZero(deep) > 1000);
    cv::Mat3b expected;
    layer.convertTo(expected, CV_8U);
    double worst = 0;
    cv::minMaxLoc(difference(out, expected), nullptr, &worst, nullptr, nullptr, deep);
    CHECK(worst <= 1);
  }
}
