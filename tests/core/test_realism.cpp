// persona eval's realism figures on constructed composites with known answers: a face pasted
// with a step or blended without one, a colour cast of known size, a pale blotch.
#include <catch2/catch.hpp>

#include <cmath>
#include <random>

#include <opencv2/imgproc.hpp>

#include "eval/realism.hpp"

using namespace persona;

namespace {

// A frame of skin-coloured texture: smooth shading plus blurred noise of `detail` (gray
// levels before the blur) for the gradients of real skin, hair and edges.
cv::Mat3b skin_frame(cv::Size size, unsigned seed, double detail = 12) {
  cv::Mat1f noise(size);
  cv::RNG rng(seed);
  rng.fill(noise, cv::RNG::NORMAL, 0, detail);
  cv::GaussianBlur(noise, noise, {0, 0}, 1.5);
  cv::Mat3b out(size);
  for (int y = 0; y < size.height; ++y)
    for (int x = 0; x < size.width; ++x) {
      const float shade = 0.9f + 0.2f * float(x) / size.width + noise(y, x) / 255;
      out(y, x) =
          cv::Vec3b(cv::saturate_cast<uchar>(120 * shade), cv::saturate_cast<uchar>(145 * shade),
                    cv::saturate_cast<uchar>(190 * shade));
    }
  return out;
}

cv::Mat1b ellipse_mask(cv::Size size, cv::Point centre, cv::Size axes) {
  cv::Mat1b m(size, uchar(0));
  cv::ellipse(m, centre, axes, 0, 0, 360, 255, cv::FILLED);
  return m;
}

// `driver` with `inside` added where `alpha` (0-1) says.
cv::Mat3b blend(const cv::Mat3b& driver, const cv::Mat3b& inside, const cv::Mat1f& alpha) {
  cv::Mat3b out = driver.clone();
  for (int y = 0; y < out.rows; ++y)
    for (int x = 0; x < out.cols; ++x)
      for (int k = 0; k < 3; ++k)
        out(y, x)[k] = cv::saturate_cast<uchar>(alpha(y, x) * inside(y, x)[k] +
                                                (1 - alpha(y, x)) * driver(y, x)[k]);
  return out;
}

double iou(const cv::Mat1b& a, const cv::Mat1b& b) {
  return double(cv::countNonZero(a & b)) / cv::countNonZero(a | b);
}

}  // namespace

TEST_CASE("realism: CIEDE2000 reproduces Sharma, Wu and Dalal's test data", "[eval][realism]") {
  // Table 1 of the paper (2005): pairs across the hue wrap, neutral greys and saturated blues.
  struct Pair {
    cv::Vec3d a, b;
    double de;
  };
  const Pair pairs[] = {{{50, 2.6772, -79.7751}, {50, 0, -82.7485}, 2.0425},
                        {{50, 3.1571, -77.2803}, {50, 0, -82.7485}, 2.8615},
                        {{50, 2.8361, -74.0200}, {50, 0, -82.7485}, 3.4412},
                        {{50, -1.3802, -84.2814}, {50, 0, -82.7485}, 1.0000},
                        {{50, 2.5, 0}, {73, 25, -18}, 27.1492},
                        {{50, 2.5, 0}, {61, -5, 29}, 22.8977},
                        {{50, 2.5, 0}, {56, -27, -3}, 31.9030},
                        {{50, 2.5, 0}, {58, 24, 15}, 19.4535},
                        {{84.25, 5.74, 96}, {84.46, 8.88, 96.49}, 1.6743}};
  for (const Pair& p : pairs) {
    CHECK(eval::ciede2000(p.a, p.b) == Approx(p.de).margin(1e-4));
    CHECK(eval::ciede2000(p.b, p.a) == Approx(p.de).margin(1e-4));  // symmetric
  }
  CHECK(eval::ciede2000({60, 10, 20}, {60, 10, 20}) == 0);
}

TEST_CASE("realism: the replaced region is found from the frames alone", "[eval][realism]") {
  const cv::Size size(320, 240);
  const cv::Mat3b driver = skin_frame(size, 1);
  const cv::Mat1b face = ellipse_mask(size, {160, 125}, {45, 55});
  const cv::Mat1b pasted = ellipse_mask(size, {160, 120}, {60, 75});
  cv::Mat3b other = skin_frame(size, 2) - cv::Scalar(30, 30, 30);
  cv::Mat1f alpha;
  pasted.convertTo(alpha, CV_32F, 1 / 255.0);
  const cv::Mat3b output = blend(driver, other, alpha);
  const eval::RealismParams params;
  const cv::Mat1b region = eval::replaced_region(driver, output, face, params);
  REQUIRE_FALSE(region.empty());
  CHECK(iou(region, pasted) > 0.97);
  // The frame as it was, and a face drawn over a background that replaced everything
  // around it, are no composite.
  CHECK(eval::replaced_region(driver, driver, face, params).empty());
  CHECK(eval::replaced_region(driver, other, face, params).empty());
}

TEST_CASE("realism: the seam reads a pasted step, not a blend that carries the frame",
          "[eval][realism]") {
  // The border of a face in a frame runs along its jaw, hairline and ears: measured on
  // samples/aoc, its normal derivative is 8-13 gray levels (RMS) a pixel; this frame's 3.7,
  // the least a real border has.
  const cv::Size size(320, 240);
  const cv::Mat3b driver = skin_frame(size, 3, 80);
  const cv::Mat1b face = ellipse_mask(size, {160, 125}, {45, 55});
  const cv::Mat1b pasted = ellipse_mask(size, {160, 120}, {60, 75});
  const eval::RealismParams params;
  const auto seam = [&](const cv::Mat3b& output) {
    const cv::Mat1b region = eval::replaced_region(driver, output, face, params);
    REQUIRE_FALSE(region.empty());
    const eval::SeamEnergy e = eval::seam_energy(driver, output, region, params);
    return e.output / e.driver;
  };
  // Another face 25 levels darker, pasted with a hard edge: a step at the border.
  const cv::Mat3b darker = skin_frame(size, 4, 80) - cv::Scalar(25, 25, 25);
  cv::Mat1f hard;
  pasted.convertTo(hard, CV_32F, 1 / 255.0);
  const double step = seam(blend(driver, darker, hard));
  // The same change reached smoothly: the frame's own texture with a darkening that grows
  // from nothing at the border (a gradient-domain blend's result): the border is the frame's.
  cv::Mat1f ramp;
  cv::distanceTransform(pasted, ramp, cv::DIST_L2, 5);
  ramp = cv::min(ramp / 40, 1);
  const cv::Mat3b smooth = blend(driver, driver - cv::Scalar(25, 25, 25), ramp);
  const double blended = seam(smooth);
  const cv::Mat1b region = eval::replaced_region(driver, smooth, face, params);
  INFO("step " << step << ", smooth " << blended << ", driver's RMS derivative "
               << std::sqrt(eval::seam_energy(driver, smooth, region, params).driver));
  CHECK(step > 3);  // measured 4.4: the 25-level step over the band's 7 px
  CHECK(blended < 1.2);
  CHECK(blended > 0.8);
  // The faded change is followed out to where it differs by changed_low (5 of 25 levels: 8 px
  // in from the paste's edge, IoU 0.77), not only to changed_level (13 px, IoU 0.65).
  eval::RealismParams unfollowed = params;
  unfollowed.changed_grow_px = 0;
  const double followed_iou = iou(region, pasted);
  const double unfollowed_iou =
      iou(eval::replaced_region(driver, smooth, face, unfollowed), pasted);
  INFO("IoU with the paste: followed " << followed_iou << ", not " << unfollowed_iou);
  CHECK(followed_iou > 0.74);
  CHECK(unfollowed_iou < 0.7);
}

TEST_CASE("realism: the colour step at the border is the cast's CIEDE2000", "[eval][realism]") {
  const cv::Size size(320, 240);
  const cv::Mat3b driver = skin_frame(size, 5);
  const cv::Mat1b face = ellipse_mask(size, {160, 125}, {45, 55});
  const cv::Mat1b pasted = ellipse_mask(size, {160, 120}, {60, 75});
  const eval::RealismParams params;
  // The driver's own skin with a known cast in Lab: +12 lightness, +6 towards red.
  cv::Mat3f lab, cast;
  driver.convertTo(lab, CV_32F, 1 / 255.0);
  cv::cvtColor(lab, lab, cv::COLOR_BGR2Lab);
  lab.forEach([](cv::Vec3f& c, const int*) { c += cv::Vec3f(12, 6, 0); });
  cv::cvtColor(lab, cast, cv::COLOR_Lab2BGR);
  cv::Mat3b cast8;
  cast.convertTo(cast8, CV_8U, 255);
  cv::Mat1f alpha;
  pasted.convertTo(alpha, CV_32F, 1 / 255.0);
  const cv::Mat3b output = blend(driver, cast8, alpha);
  const cv::Mat1b region = eval::replaced_region(driver, output, face, params);
  REQUIRE_FALSE(region.empty());
  // The expected step: the cast applied to the skin's mean colour.
  const cv::Scalar m = cv::mean(lab, pasted);
  const cv::Vec3d skin(m[0] - 12, m[1] - 6, m[2]);
  const double expected = eval::ciede2000(skin, skin + cv::Vec3d(12, 6, 0));
  const double measured = eval::border_colour_difference(driver, output, region, face, params);
  INFO("expected " << expected << ", measured " << measured);
  CHECK(measured == Approx(expected).margin(0.3));  // measured 10.29 against 10.30
  // The driver against itself (the region taken from the cast): no step.
  CHECK(std::abs(eval::border_colour_difference(driver, driver, region, face, params)) < 1e-9);
}

TEST_CASE("realism: a pale blotch stands out of the puppet's photos, their own detail does not",
          "[eval][realism]") {
  const cv::Size grid(120, 140);
  const cv::Mat1b mask = ellipse_mask(grid, {60, 70}, {50, 62});
  std::vector<cv::Mat3b> photos;
  std::vector<cv::Mat1b> visible;
  for (unsigned i = 0; i < 40; ++i) {
    photos.push_back(skin_frame(grid, 100 + i));
    visible.push_back(mask.clone());
  }
  eval::RealismParams params;
  const eval::HighlightReference reference(photos, visible, mask, params);
  const double own = reference.photos_share();
  INFO("photos' share " << own);
  CHECK(own > 0);
  CHECK(own < 0.05);  // the 95th percentile, and the largest within 2 px
  // A photo the reference never saw, of the same kind, stands out as little.
  const cv::Mat3b unseen = skin_frame(grid, 7);
  CHECK(reference.share(unseen, mask) < 1.5 * own);  // measured 0.0174 against 0.0170
  // The same photo with a pale blotch of radius 5 px (+40 levels): the blotch is counted.
  cv::Mat3b blotched = unseen.clone();
  const cv::Mat1b blotch = ellipse_mask(grid, {40, 60}, {5, 5});
  cv::add(blotched, cv::Scalar(40, 40, 40), blotched, blotch);
  const cv::Mat1b out = reference.standing_out(blotched, mask);
  CHECK(cv::countNonZero(out & blotch) > 0.9 * cv::countNonZero(blotch));
  CHECK(reference.share(blotched, mask) >
        reference.share(unseen, mask) +
            0.5 * cv::countNonZero(blotch) / double(cv::countNonZero(mask)));
}
