#include <catch2/catch.hpp>

#include "filters/pose.hpp"
#include "synthetic_face.hpp"

using namespace persona;

TEST_CASE("pose stage: a head turning through +-40 deg yaw is followed within 1 deg", "[pose]") {
  test::TemplateFixture T;
  PersonaModel driver;  // the template as the driver's model
  driver.grid = T.grid;
  driver.mask = T.shape.mask;
  driver.mean_depth = T.shape.depth;
  driver.mean_fiducials = T.frontal.landmarks;

  PoseStage stage(driver, PoseParams::from_config(T.config));
  const FrameFormat fmt{640, 480, 30};
  stage.configure(fmt);
  const Camera cam = Camera::for_image({640, 480}, T.config.real("frontalize.focal_factor", 0, 10));
  FrameRecord rec;
  double worst = 0;
  int frames = 0;
  // A sweep from -40 to +40 deg yaw with some pitch and roll, warm-started frame to frame,
  // and a lost face in the middle (the stage must start afresh after it).
  for (int i = 0; i <= 80; ++i) {
    const double yaw = -40 + i, pitch = 10 * std::sin(i * 0.1), roll = 5 * std::cos(i * 0.07);
    const Pose truth = pose_from_angles({yaw, pitch, roll}, {2.0 - 0.05 * i, 1.0, 45.0 + 0.1 * i});
    rec.landmarks =
        i == 40 ? std::vector<cv::Point2f>{} : test::project_landmarks(T.frontal, truth, cam);
    stage.process(rec);
    if (i == 40) {
      CHECK_FALSE(rec.pose.has_value());
      continue;
    }
    REQUIRE(rec.pose.has_value());
    worst = std::max(worst, rotation_difference_deg(*rec.pose, truth));
    CHECK(cv::norm(rec.pose->t - truth.t) < 0.2);
    ++frames;
  }
  INFO("worst rotation error " << worst << " deg");
  CHECK(worst < 1.0);
  CHECK(frames == 80);
  CHECK(rec.camera.focal == Approx(cam.focal));
}
