#include <catch2/catch.hpp>

#include <opencv2/imgproc.hpp>

#include "face/landmarks.hpp"
#include "math/simd_dispatch.hpp"
#include "synthetic_face.hpp"

using namespace persona;

namespace {
const cv::Size kPhoto(640, 480);
}

TEST_CASE("frontalize: the template at known yaw/pitch/roll gives back its pose within 1 deg",
          "[frontalize]") {
  test::TemplateFixture T;
  const FrontalizeParams params = FrontalizeParams::from_config(T.config);
  const Camera cam = Camera::for_image(kPhoto, params.focal_factor);
  int cases = 0;
  for (double yaw : {-30.0, -15.0, 0.0, 20.0, 30.0})
    for (double pitch : {-20.0, 0.0, 25.0})
      for (double roll : {-15.0, 0.0, 10.0}) {
        const Pose truth = pose_from_angles({yaw, pitch, roll}, {1.5, -2.0, 45.0});
        const auto lm = test::project_landmarks(T.frontal, truth, cam);
        const Frontalization f = frontalize(lm, kPhoto, T.frontal, T.grid, params);
        INFO("yaw " << yaw << " pitch " << pitch << " roll " << roll);
        CHECK(rotation_difference_deg(f.pose, truth) < 1.0);
        const HeadAngles a = head_angles(f.pose);
        CHECK(a.yaw == Approx(yaw).margin(1.0));
        CHECK(a.pitch == Approx(pitch).margin(1.0));
        CHECK(a.roll == Approx(roll).margin(1.0));
        CHECK(f.fit_error < 1e-3);
        // The photo's landmarks land back on the template's grid positions, wherever the
        // camera sees them (a hidden point's image position belongs to the surface in front).
        int seen = 0;
        for (int i : kFiducialIndices)
          if (f.visible(cv::Point(T.frontal.landmarks[i]))) {
            INFO("landmark " << i);
            CHECK(cv::norm(f.fiducials[i] - T.frontal.landmarks[i]) < 0.1);
            ++seen;
          }
        CHECK(seen >= 35);
        ++cases;
      }
  CHECK(cases == 45);
}

TEST_CASE("frontalize: the warp undoes a rendered pose, and hides what the camera cannot see",
          "[frontalize]") {
  test::TemplateFixture T;
  const FrontalizeParams params = FrontalizeParams::from_config(T.config);
  const Camera cam = Camera::for_image(kPhoto, params.focal_factor);
  const cv::Mat3b texture = test::grid_texture(T.grid.size());
  cv::Mat1b interior;
  cv::erode(T.shape.mask, interior, cv::Mat(), cv::Point(-1, -1), 3);

  double visible_frontal = 0, visible_turned = 0;
  for (double yaw : {0.0, 35.0}) {
    const Pose truth = pose_from_angles({yaw, 5, 0}, {0, 0, 40});
    const cv::Mat3b photo = test::render_face(T.shape, texture, T.grid, truth, cam, kPhoto);
    const Frontalization f = frontalize(test::project_landmarks(T.frontal, truth, cam), kPhoto,
                                        T.frontal, T.grid, params);
    cv::Mat3b warped;
    cv::remap(photo, warped, f.map, cv::noArray(), cv::INTER_LINEAR);
    cv::Mat1b check = interior & f.visible;
    cv::Mat1b seen;
    cv::erode(check, seen, cv::Mat(), cv::Point(-1, -1), 1);
    cv::Mat diff;
    cv::absdiff(warped, texture, diff);
    const double mean_err = cv::mean(diff, seen)[0];
    INFO("yaw " << yaw << ": mean abs error " << mean_err);
    CHECK(mean_err < 6.0);
    const double frac = cv::countNonZero(f.visible & interior) / double(cv::countNonZero(interior));
    (yaw == 0 ? visible_frontal : visible_turned) = frac;
    // Turning towards image right hides the +x cheek: masked out, not smeared.
    if (yaw > 0) {
      const int far_col = static_cast<int>(T.grid.origin_u + 6.5 * T.grid.px_per_cm);
      const int near_col = static_cast<int>(T.grid.origin_u - 6.5 * T.grid.px_per_cm);
      const int row = static_cast<int>(T.grid.origin_v);
      const cv::Rect far(far_col - 3, row - 10, 6, 20), near(near_col - 3, row - 10, 6, 20);
      CHECK(cv::countNonZero(f.visible(far)) < 0.2 * far.area());
      CHECK(cv::countNonZero(f.visible(near)) > 0.8 * near.area());
    }
  }
  // Near frontal only the steepest rim of the oval faces away by more than min_facing.
  CHECK(visible_frontal > 0.95);
  CHECK(visible_turned < visible_frontal - 0.05);
}

TEST_CASE("frontalize: the AVX2 projection gives the generic loop's map and visibility",
          "[frontalize]") {
  if (!cpu_has_avx2_fma()) {
    WARN("no AVX2 here: only the generic loop runs, nothing to compare");
    return;
  }
  test::TemplateFixture T;
  const FrontalizeParams params = FrontalizeParams::from_config(T.config);
  const Camera cam = Camera::for_image(kPhoto, params.focal_factor);
  // Frontal, turned far enough to hide a cheek, and so near and off-centre that part of the
  // face leaves the photo.
  for (const Pose& pose :
       {pose_from_angles({0, 5, 0}, {0, 0, 40}), pose_from_angles({40, -10, 8}, {2, 1, 45}),
        pose_from_angles({-15, 20, -5}, {-9, 5, 22})}) {
    cv::Mat2f map, map_generic;
    cv::Mat1b visible, visible_generic;
    frontal_map(pose, cam, kPhoto, T.frontal, T.grid, params, map, visible, true);
    frontal_map(pose, cam, kPhoto, T.frontal, T.grid, params, map_generic, visible_generic, false);
    CHECK(cv::norm(map, map_generic, cv::NORM_INF) == 0);
    CHECK(cv::countNonZero(visible != visible_generic) == 0);
    const int seen = cv::countNonZero(visible_generic);
    CHECK(seen > 1000);
    CHECK(seen < cv::countNonZero(T.shape.mask));
  }
}
