#include <catch2/catch.hpp>

#include <limits>
#include <random>

#include <opencv2/calib3d.hpp>

#include "face/landmarks.hpp"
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

TEST_CASE("pose refinement: OpenCV's iterative PnP's minimum, from a tracked start", "[pose]") {
  // The template's 49 fiducials seen at several poses with 1 px of landmark noise, each
  // refined from a start a few degrees and centimetres off: the same minimum of the
  // reprojection error as cv::solvePnP(SOLVEPNP_ITERATIVE) reaches from there.
  test::TemplateFixture T;
  std::vector<cv::Point3f> model;
  for (int i : kFiducialIndices) model.push_back(T.frontal.landmarks3d[i]);
  const Camera cam = Camera::for_image({1280, 720}, 1.2);
  std::mt19937 rng(5);
  std::normal_distribution<float> noise(0.f, 1.f);
  for (const HeadAngles a : {HeadAngles{0, 0, 0}, HeadAngles{-35, 10, 5}, HeadAngles{30, -15, -8},
                             HeadAngles{10, 25, 12}}) {
    const Pose truth = pose_from_angles(a, {3, -2, 55});
    std::vector<cv::Point2f> image;
    for (const cv::Point3f& X : model) {
      const cv::Point2d p = truth.project(X, cam);
      image.emplace_back(float(p.x) + noise(rng), float(p.y) + noise(rng));
    }
    const Pose start =
        pose_from_angles({a.yaw + 4, a.pitch - 3, a.roll + 2}, truth.t + cv::Vec3d(0.5, -0.4, 2));
    const Pose ours = refine_pose(model, image, cam, start);
    cv::Mat rvec, tvec = cv::Mat(start.t).clone(), R;
    cv::Rodrigues(cv::Mat(start.R), rvec);
    cv::solvePnP(model, image, cam.matrix(), cv::noArray(), rvec, tvec, true,
                 cv::SOLVEPNP_ITERATIVE);
    cv::Rodrigues(rvec, R);
    Pose opencv;
    opencv.R = cv::Matx33d(R);
    opencv.t = cv::Vec3d(tvec);
    INFO("yaw " << a.yaw << ": rms " << reprojection_rms(model, image, cam, ours) << " px ours, "
                << reprojection_rms(model, image, cam, opencv) << " px OpenCV's");
    CHECK(rotation_difference_deg(ours, opencv) < 1e-3);
    CHECK(cv::norm(ours.t - opencv.t) < 1e-3);
    CHECK(reprojection_rms(model, image, cam, ours) <=
          reprojection_rms(model, image, cam, opencv) + 1e-9);
    CHECK(rotation_difference_deg(ours, truth) < 1.0);
  }
}

TEST_CASE("pose stage: landmarks no face can have give no face, and the next face is followed",
          "[pose]") {
  test::TemplateFixture T;
  PersonaModel driver;
  driver.grid = T.grid;
  driver.mask = T.shape.mask;
  driver.mean_depth = T.shape.depth;
  driver.mean_fiducials = T.frontal.landmarks;
  PoseStage stage(driver, PoseParams::from_config(T.config));
  stage.configure({640, 480, 30});
  const Camera cam = Camera::for_image({640, 480}, T.config.real("frontalize.focal_factor", 0, 10));
  const Pose truth = pose_from_angles({10, 5, 0}, {1.0, 0.5, 45.0});
  const std::vector<cv::Point2f> face = test::project_landmarks(T.frontal, truth, cam);

  std::vector<std::pair<std::string, std::vector<cv::Point2f>>> bad;
  bad.emplace_back("all at one point", std::vector<cv::Point2f>(68, {320, 240}));
  std::vector<cv::Point2f> line;
  for (int i = 0; i < 68; ++i) line.emplace_back(100 + 5.f * i, 120 + 2.5f * i);
  bad.emplace_back("on a line", line);
  auto nan = face;
  nan[30].x = std::numeric_limits<float>::quiet_NaN();
  bad.emplace_back("one not a number", nan);
  auto far = face;
  for (auto& p : far) p.x += 1e7f;
  bad.emplace_back("far outside the frame", far);
  bad.emplace_back("too few", std::vector<cv::Point2f>(face.begin(), face.begin() + 20));
  for (const auto& [what, landmarks] : bad) {
    INFO(what);
    FrameRecord rec;
    rec.landmarks = landmarks;
    REQUIRE_NOTHROW(stage.process(rec));
    CHECK_FALSE(rec.pose.has_value());
    CHECK(rec.landmarks.empty());
    // The face after it is solved afresh, as after a loss.
    rec.landmarks = face;
    stage.process(rec);
    REQUIRE(rec.pose.has_value());
    CHECK(rotation_difference_deg(*rec.pose, truth) < 0.5);
  }
}

TEST_CASE("plausible poses: finite, in front of the camera, not beyond 100 m", "[pose]") {
  Pose p;
  CHECK(plausible_pose(p));
  p.t[2] = -50;
  CHECK_FALSE(plausible_pose(p));
  p.t[2] = 0.5;
  CHECK_FALSE(plausible_pose(p));
  p.t = {0, 2e4, 50};
  CHECK_FALSE(plausible_pose(p));
  p = Pose{};
  p.R(1, 1) = std::numeric_limits<double>::infinity();
  CHECK_FALSE(plausible_pose(p));
}
