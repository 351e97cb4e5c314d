// The per-photo checks of `persona build` on a real face (samples/stills/astronaut.png):
// accepted as it is, and rejected for the right reason when the photo or the limits change.
#include <catch2/catch.hpp>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "build/build_model.hpp"

using namespace persona;

namespace {

std::string check(const cv::Mat& photo, const std::vector<std::string>& sets = {}) {
  Config cfg = Config::load_default();
  for (const auto& s : sets) cfg.set(s);
  ModelBuilder builder(cfg);
  return builder.add_photo(0, "astronaut", photo);
}

}  // namespace

TEST_CASE("photo checks: a real face is accepted, and each rejection has its reason",
          "[integration][photo_checks]") {
  const cv::Mat photo = cv::imread(std::string(PERSONA_SAMPLES_DIR) + "/stills/astronaut.png");
  REQUIRE(!photo.empty());
  CHECK(check(photo) == "");

  // No face: the photo upside down defeats the frontal HOG detector; so does a blank.
  cv::Mat flipped;
  cv::flip(photo, flipped, -1);
  CHECK(check(flipped) == rejection::kNoFace);
  CHECK(check(cv::Mat3b(480, 640, cv::Vec3b(128, 128, 128))) == rejection::kNoFace);

  // Tiny face: the astronaut's face box is 88 px wide in the 512 px photo.
  CHECK(check(photo, {"detect.min_face_px=120"}) == rejection::kTinyFace);
  CHECK(check(photo, {"detect.min_face_px=80"}) == "");

  // Bad fit: the 49 fiducials reproject against the rigid template with an RMS error of
  // 5.9 % of the inter-ocular distance here; a limit of 3 % rejects the photo.
  CHECK(check(photo, {"detect.max_fit_error=0.03"}) == rejection::kBadFit);

  // Turned away: her head is pitched by about 30 deg in the template's frame.
  CHECK(check(photo, {"detect.max_angle_deg=20.0"}) == rejection::kTurnedAway);
}
