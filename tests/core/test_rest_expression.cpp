#include <catch2/catch.hpp>

#include <cmath>

#include "face/landmarks.hpp"
#include "geometry/bilinear.hpp"
#include "transfer/deformation_transfer.hpp"
#include "transfer/rest_expression.hpp"

using namespace persona;

namespace {

// A frontal face of 68 landmarks on a 120 x 120 grid: eye corners 36 and 45 `iod` px apart
// on row 50, the inner lips (60-67) closed on row 80; every other landmark on a circle.
std::vector<cv::Point2f> face(float iod) {
  std::vector<cv::Point2f> l(kLandmarks);
  for (int k = 0; k < kLandmarks; ++k)
    l[k] = {60 + 0.9f * iod * std::cos(0.0924f * k), 60 + 0.9f * iod * std::sin(0.0924f * k)};
  l[ibug::kRightEyeOuter] = {60 - iod / 2, 50};
  l[ibug::kLeftEyeOuter] = {60 + iod / 2, 50};
  l[60] = {60 - 0.25f * iod, 80}, l[64] = {60 + 0.25f * iod, 80};
  for (int k = 0; k < 3; ++k) l[61 + k] = l[67 - k] = {60 + 0.15f * iod * (k - 1), 80};
  return l;
}

// How the constructed puppet opens its mouth by s px of gap: the lower inner lip and the
// chin (jaw 6-10) down by 0.8 s, the upper inner lip up by 0.2 s.
std::vector<cv::Point2f> opened(std::vector<cv::Point2f> l, float s) {
  for (int k : {65, 66, 67, 6, 7, 8, 9, 10}) l[k].y += 0.8f * s;
  for (int k : {61, 62, 63}) l[k].y -= 0.2f * s;
  return l;
}

CanonicalGrid grid120() {
  CanonicalGrid g;
  g.width = g.height = 120, g.px_per_cm = 10, g.origin_u = g.origin_v = 60;
  return g;
}

// A puppet whose photos open their mouths 0-10 px (mean 5), `iod` 40 px.
PersonaModel talking_puppet() {
  PersonaModel m;
  m.grid = grid120();
  m.mean_fiducials = opened(face(40), 5);
  for (int i = 0; i <= 10; ++i) {
    AlignedPhoto p;
    p.fiducials = opened(face(40), float(i));
    m.photos.push_back(p);
  }
  return m;
}

}  // namespace

TEST_CASE("rest: the puppet's mouth opens along its own mode to the driver's gap", "[rest]") {
  const PersonaModel puppet = talking_puppet();
  PersonaModel driver;
  driver.grid = grid120();
  RestParams params;
  params.tps_lambda = 0;

  SECTION("a closed-mouth driver closes the talking puppet's mouth") {
    driver.mean_fiducials = face(60);  // another size: the gap is compared per inter-ocular
    const auto rest = rest_fiducials(puppet, driver, params);
    CHECK(mouth_gap_px(puppet.mean_fiducials) == Approx(5));
    CHECK(mouth_gap_px(rest) == Approx(0).margin(1e-4));
    // Along the puppet's mode: its chin rises by 0.8 of the gap, its brows stay.
    CHECK(rest[8].y - puppet.mean_fiducials[8].y == Approx(-4).margin(1e-4));
    CHECK(rest[66].y - puppet.mean_fiducials[66].y == Approx(-4).margin(1e-4));
    CHECK(rest[62].y - puppet.mean_fiducials[62].y == Approx(1).margin(1e-4));
    for (int k = 17; k <= 47; ++k) CHECK(cv::norm(rest[k] - puppet.mean_fiducials[k]) < 1e-4);
  }
  SECTION("a driver whose mean is open 0.3 inter-ocular opens it to 12 px of 40") {
    driver.mean_fiducials = opened(face(60), 18);
    const auto rest = rest_fiducials(puppet, driver, params);
    CHECK(mouth_gap_px(rest) / inter_ocular(rest) == Approx(0.3).margin(1e-5));
  }
  SECTION("off, or a puppet whose photos never open: its mean") {
    driver.mean_fiducials = face(60);
    params.match_mouth = false;
    CHECK(rest_fiducials(puppet, driver, params) == puppet.mean_fiducials);
    params.match_mouth = true;
    PersonaModel still = puppet;
    for (auto& p : still.photos) p.fiducials = puppet.mean_fiducials;
    CHECK(rest_fiducials(still, driver, params) == puppet.mean_fiducials);
    CHECK(rest_offset(still, puppet.mean_fiducials, 10).empty());
  }
  SECTION("the dense offset moves each fiducial to its rest") {
    driver.mean_fiducials = face(60);
    const auto rest = rest_fiducials(puppet, driver, params);
    const cv::Mat2f offset = rest_offset(puppet, rest, 0);
    REQUIRE(offset.size() == cv::Size(120, 120));
    // The spline interpolates (lambda 0); bilinear between pixels here: 0.02 px.
    for (int k : {8, 62, 66, 30}) {
      const cv::Point2f m = puppet.mean_fiducials[k];
      const cv::Vec2f o = bilinear(offset, m);
      INFO("landmark " << k);
      CHECK(cv::norm(cv::Point2f(o[0], o[1]) - (rest[k] - m)) < 0.02);
    }
  }
}

TEST_CASE("rest: a still driver moves the puppet to its rest and no further", "[rest]") {
  // A flat puppet: the rest's offset along the face is the whole displacement (model +y is
  // grid -v), whatever the correspondence.
  const CanonicalGrid g = grid120();
  const GridSurface flat = grid_surface(cv::Mat1f::zeros(120, 120), cv::Mat1b(120, 120, 255), g);
  TransferParams params;
  params.px_per_cm = g.px_per_cm;
  DeformationTransfer transfer(flat, flat, GridCorrespondence::identity({120, 120}), params);
  cv::Mat2f offset(120, 120);
  for (int v = 0; v < 120; ++v)
    for (int u = 0; u < 120; ++u)
      offset(v, u) = {0.5f * std::sin(0.1f * u), -2.f * std::exp(-0.01f * (v - 80) * (v - 80))};
  transfer.set_rest(offset);
  const cv::Mat3f& d = transfer.process(cv::Mat3f::zeros(120, 120));
  double worst = 0;
  for (int v = 10; v < 110; ++v)
    for (int u = 10; u < 110; ++u) {
      const cv::Vec3f want(offset(v, u)[0] / 10, -offset(v, u)[1] / 10, 0);
      worst = std::max(worst, cv::norm(d(v, u) - want));
    }
  INFO("worst error: " << worst << " cm");
  CHECK(worst < 1e-5);
  transfer.set_rest({});
  const cv::Mat3f inner = transfer.process(cv::Mat3f::zeros(120, 120))(cv::Rect(10, 10, 100, 100));
  CHECK(cv::norm(inner, cv::NORM_INF) < 1e-6);
}
