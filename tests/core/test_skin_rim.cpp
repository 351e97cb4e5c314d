// The composite's rim on a constructed face: hair over the forehead reaching the outline
// stays the frame's; the driver's own eyes, enclosed by skin within the rim, are covered.
#include <catch2/catch.hpp>

#include <opencv2/imgproc.hpp>

#include "render/skin_rim.hpp"

using namespace persona;

TEST_CASE("skin rim: the frame's hair at the outline stays, the driver's eyes do not") {
  const cv::Size size(200, 240);
  cv::Mat1f coverage(size, 0.f);
  cv::ellipse(coverage, {100, 120}, {90, 110}, 0, 0, 360, 1.f, cv::FILLED);
  cv::Mat1f skin(size, 1.f);
  cv::rectangle(skin, cv::Rect(0, 0, 200, 40), 0.f, cv::FILLED);  // a fringe over the forehead
  // Two eyes near the face's sides, inside the rim (30 px wide), skin all around them.
  for (const int cx : {30, 170}) cv::ellipse(skin, {cx, 110}, {8, 5}, 0, 0, 360, 0.f, cv::FILLED);
  cv::GaussianBlur(skin, skin, {0, 0}, 1.5);  // the skin map is soft

  SkinRim rim;
  const cv::Mat1f& keep = rim.keep(coverage, skin, 30);
  CHECK(keep(25, 100) == Approx(0).margin(0.01));  // the fringe at the outline: the frame's
  for (const int cx : {30, 170}) {
    CAPTURE(cx);
    CHECK(keep(110, cx) == 1.f);      // the eye: the puppet's
    CHECK(keep(110, cx + 9) == 1.f);  // and the soft edge around it
  }
  CHECK(keep(120, 100) == 1.f);  // deep inside
  // Without skin near the outline the rim is the skin map: the fringe's edge is kept soft.
  CHECK(keep(40, 100) > 0.2f);
  CHECK(keep(40, 100) < 0.8f);
}
