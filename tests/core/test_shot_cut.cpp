// The shot-cut detector on frames with known answers: motion and a fade within a shot are no
// cut; another scene, a cut to black and back are.
#include <catch2/catch.hpp>

#include <opencv2/imgproc.hpp>

#include "video/shot_cut.hpp"

using namespace persona;

namespace {

// A scene of 640x480 (and a margin to pan over): a smooth textured surface lit by a gradient
// along `direction` (0: brighter to the right, 1: darker downwards), as two shots of
// different places differ in where their bright and dark parts lie.
cv::Mat3b scene(unsigned seed, int direction) {
  cv::RNG rng(seed);
  cv::Mat1f texture(480 + 64, 640 + 64);
  rng.fill(texture, cv::RNG::NORMAL, 0, 40);
  cv::GaussianBlur(texture, texture, {0, 0}, 4);
  cv::Mat3b s(texture.size());
  for (int y = 0; y < s.rows; ++y)
    for (int x = 0; x < s.cols; ++x) {
      const float light = direction == 0 ? 30 + 190.f * x / s.cols : 220 - 190.f * y / s.rows;
      const float v = light + texture(y, x);
      s(y, x) = cv::Vec3b::all(cv::saturate_cast<uchar>(v));
    }
  return s;
}
cv::Mat3b view(const cv::Mat3b& s, int dx, int dy) {
  return s(cv::Rect(32 + dx, 32 + dy, 640, 480)).clone();
}

}  // namespace

TEST_CASE("shot cut: motion within a shot is none; a new scene, black and back are cuts",
          "[shot_cut]") {
  ShotCutDetector cuts{ShotCutParams{}};
  const cv::Mat3b a = scene(1, 0), b = scene(2, 1);
  CHECK_FALSE(cuts.next(view(a, 0, 0)));  // the first frame starts nothing
  CHECK(cuts.distance() == 0);
  // A pan of 30 px right and 15 down in three steps, and the light fading by 2 % a frame.
  double within = 0;
  for (int k = 1; k <= 3; ++k) {
    cv::Mat3b frame;
    view(a, 10 * k, 5 * k).convertTo(frame, -1, 1 - 0.02 * k);
    CHECK_FALSE(cuts.next(frame));
    within = std::max(within, cuts.distance());
  }
  INFO("largest distance within the shot " << within);
  CHECK(within < ShotCutParams{}.min_distance / 2);

  CHECK(cuts.next(view(b, 0, 0)));                     // another scene
  CHECK(cuts.next(cv::Mat3b::zeros(480, 640)));        // cut to black
  CHECK_FALSE(cuts.next(cv::Mat3b::zeros(480, 640)));  // black goes on
  CHECK(cuts.next(view(b, 0, 0)));                     // and back

  cuts.reset();  // a new stream: its first frame is no cut
  CHECK_FALSE(cuts.next(cv::Mat3b::zeros(480, 640)));
  // Never, at 1.
  ShotCutDetector never{ShotCutParams{1.0}};
  never.next(view(a, 0, 0));
  CHECK_FALSE(never.next(cv::Mat3b::zeros(480, 640)));
}
