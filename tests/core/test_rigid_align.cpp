#include <catch2/catch.hpp>

#include <random>

#include "geometry/rigid_align.hpp"

using namespace persona;

TEST_CASE("rigid align: a known motion is recovered, reflections are not", "[rigid_align]") {
  std::mt19937 rng(4);
  std::uniform_real_distribution<float> U(-5, 5);
  std::vector<cv::Point3f> from(49), to, mirrored;
  for (auto& p : from) p = {U(rng), U(rng), U(rng)};
  const Pose truth = pose_from_angles({12, -7, 4}, {0.5, -1.0, 2.0});
  for (const auto& p : from) {
    const cv::Vec3d q = truth.to_camera(p);
    to.emplace_back(float(q[0]), float(q[1]), float(q[2]));
    mirrored.emplace_back(-p.x, p.y, p.z);
  }
  const Pose got = rigid_align(from, to);
  CHECK(rotation_difference_deg(got, truth) < 1e-3);
  CHECK(cv::norm(got.t - truth.t) < 1e-4);
  const Pose m = rigid_align(from, mirrored);
  CHECK(cv::determinant(m.R) == Approx(1.0));
  // Composition: aligning then posing equals posing the aligned points.
  const Pose c = compose(got, truth);
  const cv::Vec3d direct = truth.to_camera(cv::Point3f(cv::Vec3f(got.to_camera(from[3]))));
  CHECK(cv::norm(c.to_camera(from[3]) - direct) < 1e-4);
  CHECK_THROWS_AS(rigid_align({from[0], from[1]}, {to[0], to[1]}), std::invalid_argument);
}
