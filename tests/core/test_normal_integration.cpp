// Poisson integration of normals (the inverse of shape_normals) on analytic surfaces.
#include <chrono>
#include <cmath>

#include <catch2/catch.hpp>
#include <opencv2/imgproc.hpp>

#include "face/canonical.hpp"
#include "math/normal_integration.hpp"

using persona::CanonicalGrid;

namespace {

CanonicalGrid test_grid() {
  return CanonicalGrid{};
}  // 194 x 244, 12 px/cm, centred

// Surface z(X, Y) in cm on the grid, X, Y in cm (Y up, as the canonical frame).
template <class F>
cv::Mat1f surface(const CanonicalGrid& g, F f) {
  cv::Mat1f z(g.size());
  for (int v = 0; v < g.height; ++v)
    for (int u = 0; u < g.width; ++u) {
      const cv::Point3f p = g.point(float(u), float(v), 0);
      z(v, u) = static_cast<float>(f(p.x, p.y));
    }
  return z;
}

cv::Mat1b ellipse_mask(const CanonicalGrid& g) {
  cv::Mat1b m(g.size(), uchar(0));
  cv::ellipse(m, {97, 122}, {80, 105}, 0, 0, 360, 255, cv::FILLED);
  return m;
}

double rms_in(const cv::Mat1f& a, const cv::Mat1f& b, const cv::Mat1b& m) {
  double s = 0;
  int n = 0;
  for (int y = 0; y < a.rows; ++y)
    for (int x = 0; x < a.cols; ++x)
      if (m(y, x)) s += std::pow(double(a(y, x)) - b(y, x), 2), ++n;
  return std::sqrt(s / n);
}

double range_in(const cv::Mat1f& a, const cv::Mat1b& m) {
  double lo, hi;
  cv::minMaxLoc(a, &lo, &hi, nullptr, nullptr, m);
  return hi - lo;
}

}  // namespace

TEST_CASE("normal integration: a tilted plane is exact (sign and axis conventions)",
          "[normal_integration]") {
  const auto g = test_grid();
  // Slopes differ in X and Y and both are non-zero, so a swapped axis or a flipped Y fails.
  const cv::Mat1f z = surface(g, [](double X, double Y) { return 0.4 * X - 0.7 * Y + 2; });
  const cv::Mat1b mask = ellipse_mask(g);
  const cv::Mat3f n = persona::shape_normals(z, g);
  // Prior: the plane outside the mask (Dirichlet boundary), nothing inside (weight 0).
  cv::Mat1f prior = z.clone();
  prior.setTo(0, mask);
  const cv::Mat1f r = persona::integrate_normals(n, mask, prior, 0, g);
  const double e = rms_in(r, z, mask);
  INFO("plane RMS error " << e << " cm over a range of " << range_in(z, mask) << " cm");
  CHECK(e < 1e-4);
}

TEST_CASE("normal integration of a Gaussian bump and a paraboloid", "[normal_integration]") {
  const auto g = test_grid();
  const cv::Mat1b mask = ellipse_mask(g);
  const cv::Mat1f bump = surface(g, [](double X, double Y) {
    return 4 * std::exp(-((X - 1) * (X - 1) + (Y + 0.5) * (Y + 0.5)) / (2 * 2.5 * 2.5));
  });
  const cv::Mat1f bowl = surface(g, [](double X, double Y) { return -0.05 * (X * X + 2 * Y * Y); });
  for (const cv::Mat1f& z : {bump, bowl}) {
    cv::Mat1f prior = z.clone();
    prior.setTo(0, mask);  // only the boundary is known
    const cv::Mat3f n = persona::shape_normals(z, g);
    const auto t0 = std::chrono::steady_clock::now();
    const cv::Mat1f r = persona::integrate_normals(n, mask, prior, 0, g);
    const double ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    const double e = rms_in(r, z, mask), range = range_in(z, mask);
    INFO("RMS error " << e << " cm over a range of " << range << " cm");
    CHECK(e < 2e-3 * range);
    WARN("integrate_normals, " << cv::countNonZero(mask) << " unknowns: " << ms << " ms, RMS "
                               << e / range * 100 << " % of range");
  }
}

TEST_CASE("normal integration: a large prior weight returns the prior", "[normal_integration]") {
  const auto g = test_grid();
  const cv::Mat1b mask = ellipse_mask(g);
  const cv::Mat1f z = surface(g, [](double X, double Y) { return std::sin(X) * std::cos(Y / 2); });
  const cv::Mat1f prior = surface(g, [](double X, double Y) { return 0.1 * X * Y - 1; });
  const cv::Mat3f n = persona::shape_normals(z, g);
  const cv::Mat1f strong = persona::integrate_normals(n, mask, prior, 1e9, g);
  double worst = cv::norm(strong, prior, cv::NORM_INF);
  INFO("max |z - prior| with weight 1e9: " << worst);
  CHECK(worst < 1e-5);
  // A weak prior (equal to the surface outside the mask, different inside) gives way to the
  // normals: the result is the surface, not the prior.
  cv::Mat1f boundary = prior.clone();
  z.copyTo(boundary, ~mask);
  const cv::Mat1f weak = persona::integrate_normals(n, mask, boundary, 1e-6, g);
  INFO("weak prior: RMS to the surface " << rms_in(weak, z, mask) << ", to the prior "
                                         << rms_in(weak, boundary, mask));
  CHECK(rms_in(weak, z, mask) < 2e-3 * range_in(z, mask));
  CHECK(rms_in(weak, boundary, mask) > 0.1 * range_in(z, mask));
  // Outside the mask the result is the prior exactly.
  cv::Mat1f diff;
  cv::absdiff(weak, boundary, diff);
  CHECK(cv::norm(diff, cv::NORM_INF, ~mask) == 0);
}

TEST_CASE("normal integration rejects bad input", "[normal_integration]") {
  const auto g = test_grid();
  const cv::Mat3f n(g.size(), cv::Vec3f(0, 0, 1));
  const cv::Mat1b mask(g.size(), uchar(255));
  const cv::Mat1f prior(g.size(), 0.f);
  CHECK_THROWS_AS(persona::integrate_normals(n, mask, cv::Mat1f(10, 10, 0.f), 0, g),
                  std::invalid_argument);
  CHECK_THROWS_AS(persona::integrate_normals(n, mask, prior, -1, g), std::invalid_argument);
  // The whole grid as unknowns (no boundary) and weight 0 still has a solution: flat.
  const cv::Mat1f r = persona::integrate_normals(n, mask, prior, 0, g);
  CHECK(cv::norm(r, cv::NORM_INF) < 1e-3);
}
