#include <catch2/catch.hpp>

#include "face/lip_mask.hpp"

using namespace persona;

TEST_CASE("lip mask: the outer lips' polygon, its bow kept, grown as asked", "[face]") {
  // Outer lips 48-59 of a 40 px wide mouth whose upper lip dips 6 px between its peaks
  // (50 and 52) at 51; the other landmarks are not read.
  std::vector<cv::Point2f> l(68, cv::Point2f(0, 0));
  const cv::Point2f outer[12] = {{30, 50}, {38, 44}, {45, 40}, {50, 46}, {55, 40}, {62, 44},
                                 {70, 50}, {62, 58}, {55, 61}, {50, 62}, {45, 61}, {38, 58}};
  for (int i = 0; i < 12; ++i) l[48 + i] = outer[i];
  const cv::Mat1b lips = outer_lip_mask(l, {100, 100}, 0);
  CHECK(lips(52, 50) == 255);  // the middle of the mouth
  CHECK(lips(42, 50) == 0);    // inside the bow's dip: not lip
  CHECK(lips(42, 45) == 255);  // under a peak
  CHECK(lips(50, 20) == 0);
  const cv::Mat1b grown = outer_lip_mask(l, {100, 100}, 3);
  CHECK(grown(42, 50) == 255);  // 2.6 px from the bow's sides
  CHECK(grown(50, 28) == 255);  // 2 px beyond the corner
  CHECK(grown(50, 25) == 0);    // 5 px beyond it
  CHECK(cv::countNonZero(grown & ~lips) > 0);
  CHECK(cv::countNonZero(lips & ~grown) == 0);
}
