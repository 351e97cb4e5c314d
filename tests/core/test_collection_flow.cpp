#include <catch2/catch.hpp>

#include <random>

#include <opencv2/imgproc.hpp>

#include "build/collection_flow.hpp"
#include "geometry/warp.hpp"
#include "synthetic_face.hpp"

using namespace persona;

namespace {

/// A smooth random displacement field: a few Gaussian bumps of a few pixels.
cv::Mat2f smooth_field(cv::Size size, std::mt19937& rng, float amplitude) {
  std::uniform_real_distribution<float> U(0, 1);
  cv::Mat2f d = cv::Mat2f::zeros(size);
  for (int b = 0; b < 4; ++b) {
    const float cx = U(rng) * size.width, cy = U(rng) * size.height;
    const float ax = (U(rng) * 2 - 1) * amplitude, ay = (U(rng) * 2 - 1) * amplitude;
    const float s = 25 + 25 * U(rng);
    for (int y = 0; y < size.height; ++y)
      for (int x = 0; x < size.width; ++x) {
        const float g = std::exp(-((x - cx) * (x - cx) + (y - cy) * (y - cy)) / (2 * s * s));
        d(y, x) += cv::Vec2f(ax * g, ay * g);
      }
  }
  return d;
}

}  // namespace

TEST_CASE("collection flow: a synthetic collection with known warps is aligned to < 0.5 px",
          "[collection_flow]") {
  test::TemplateFixture T;
  const cv::Size size = T.grid.size();
  cv::Mat1b base8;
  cv::cvtColor(test::grid_texture(size), base8, cv::COLOR_BGR2GRAY);
  cv::Mat1f base;
  base8.convertTo(base, CV_32F);

  constexpr int n = 40;
  std::mt19937 rng(7);
  std::vector<cv::Mat2f> d(n);
  cv::Mat2f mean = cv::Mat2f::zeros(size);
  for (auto& f : d) f = smooth_field(size, rng, 4.0f), mean += f / n;
  for (auto& f : d) f -= mean;  // the collection's average geometry is the base's

  // Photo i: the face's albedo under its own Lambertian light (ambient + a direction within
  // 45 deg of frontal, on the template's normals: the rank-4 model of [14]), seen through d_i.
  std::uniform_real_distribution<float> U(-1, 1);
  const cv::Mat3f& normals = T.frontal.normals;
  std::vector<FlowPhoto> photos(n);
  for (int i = 0; i < n; ++i) {
    const float ambient = 0.3f + 0.1f * U(rng);
    cv::Vec3f light(0.7f * U(rng), 0.7f * U(rng), 1.f);
    light = 0.9f * light / cv::norm(light);
    cv::Mat1f lit(size);
    for (int y = 0; y < size.height; ++y)
      for (int x = 0; x < size.width; ++x)
        lit(y, x) = base(y, x) * (ambient + std::max(0.f, light.dot(normals(y, x))));
    cv::Mat1f img;
    cv::remap(lit, img, map_from_displacement(d[i]), cv::noArray(), cv::INTER_CUBIC,
              cv::BORDER_REFLECT);
    photos[i].source = img;
    photos[i].base_map = map_from_displacement(cv::Mat2f::zeros(size));
    photos[i].base_valid = cv::Mat1b(size, 255);
  }

  cv::Mat1b interior;
  cv::erode(T.shape.mask, interior, cv::Mat(), cv::Point(-1, -1), 12);
  // Residual of photo i: where x's content really comes from, relative to the others.
  auto residual = [&](const std::vector<FlowPhoto>& ph) {
    std::vector<cv::Mat2f> r(n);
    cv::Mat2f avg = cv::Mat2f::zeros(size);
    for (int i = 0; i < n; ++i) {
      const cv::Mat2f D = ph[i].displacement.empty() ? cv::Mat2f::zeros(size) : ph[i].displacement;
      cv::Mat2f d_at;
      cv::remap(d[i], d_at, map_from_displacement(D), cv::noArray(), cv::INTER_LINEAR,
                cv::BORDER_REPLICATE);
      r[i] = D + d_at;
      avg += r[i] / n;
    }
    double sum = 0;
    int count = 0;
    for (int i = 0; i < n; ++i)
      for (int y = 0; y < size.height; ++y)
        for (int x = 0; x < size.width; ++x)
          if (interior(y, x)) sum += cv::norm(r[i](y, x) - avg(y, x)), ++count;
    return sum / count;
  };

  const double before = residual(photos);
  CollectionFlowParams params = CollectionFlowParams::from_config(T.config);
  collection_flow(photos, T.shape.mask, params);
  const double after = residual(photos);
  INFO("mean misalignment before " << before << " px, after " << after << " px");
  CHECK(before > 1.0);
  CHECK(after < 0.5);
}

TEST_CASE("collection flow: composing displacements follows the warp chain", "[collection_flow]") {
  const cv::Size size(40, 30);
  cv::Mat2f f(size, cv::Vec2f(1.5f, -0.5f)), D(size);
  for (int y = 0; y < size.height; ++y)
    for (int x = 0; x < size.width; ++x) D(y, x) = cv::Vec2f(0.1f * x, 0.05f * y);
  const cv::Mat2f E = compose_displacement(f, D);
  // x + E(x) = y + D(y) with y = x + f(x), exactly for a linear D.
  for (int y = 5; y < 25; ++y)
    for (int x = 5; x < 35; ++x) {
      const cv::Vec2f yv = cv::Vec2f(float(x), float(y)) + f(y, x);
      const cv::Vec2f expect =
          yv + cv::Vec2f(0.1f * yv[0], 0.05f * yv[1]) - cv::Vec2f(float(x), float(y));
      REQUIRE(cv::norm(E(y, x) - expect) < 1e-4);
    }
  std::vector<FlowPhoto> too_few(3);
  CHECK_THROWS_AS(collection_flow(too_few, cv::Mat1b(size, 255), CollectionFlowParams{}),
                  std::invalid_argument);
}
