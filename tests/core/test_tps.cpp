// Smooth thin-plate spline (paper eq. 1) against exact properties.
#include <chrono>
#include <cmath>
#include <random>

#include <catch2/catch.hpp>

#include "math/tps.hpp"

using persona::ThinPlateSpline;
using persona::TpsNodes;
using persona::TpsSystem;

namespace {

// 49 fiducial-like points scattered over a 194 x 244 grid, and a smooth non-affine target.
std::vector<cv::Point2f> scattered(int n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> ux(20, 174), uy(30, 214);
  std::vector<cv::Point2f> p(n);
  for (auto& q : p) q = {ux(rng), uy(rng)};
  return p;
}

std::vector<cv::Point2f> perturbed(const std::vector<cv::Point2f>& src, float amp, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> g(0, amp);
  auto dst = src;
  for (auto& q : dst) q += cv::Point2f(g(rng) + 0.05f * q.y, g(rng) - 0.03f * q.x);
  return dst;
}

}  // namespace

TEST_CASE("TPS with lambda = 0 interpolates the control points", "[tps]") {
  const auto src = scattered(49, 1), dst = perturbed(src, 4, 2);
  const ThinPlateSpline r(src, dst, 0);
  double worst = 0;
  for (size_t k = 0; k < src.size(); ++k) {
    const cv::Point2f q = r(src[k]);
    worst = std::max({worst, std::abs(double(q.x) - dst[k].x), std::abs(double(q.y) - dst[k].y)});
  }
  // float output of coordinates ~200 px has a resolution of 1.5e-5 px; 1e-6 is relative to it
  // within the double computation, so compare against the float rounding of dst.
  CHECK(worst < 1e-4);
  // And the double-precision fit itself: control points put on integer pixels, so map()
  // evaluates exactly at them.
  std::vector<cv::Point2f> isrc;
  for (const auto& p : src) isrc.emplace_back(std::round(p.x), std::round(p.y));
  std::vector<cv::Point2f> idst;  // values representable exactly in float
  for (const auto& p : dst) idst.emplace_back(std::round(p.x * 64) / 64, std::round(p.y * 64) / 64);
  const ThinPlateSpline ri(isrc, idst, 0);
  const cv::Mat2f m = ri.map({194, 244});
  double worst_map = 0, worst_op = 0;
  for (size_t k = 0; k < isrc.size(); ++k) {
    const cv::Vec2f v = m(int(isrc[k].y), int(isrc[k].x));
    worst_map = std::max(
        {worst_map, std::abs(double(v[0]) - idst[k].x), std::abs(double(v[1]) - idst[k].y)});
    const cv::Point2f q = ri(isrc[k]);
    worst_op =
        std::max({worst_op, std::abs(double(q.x) - idst[k].x), std::abs(double(q.y) - idst[k].y)});
  }
  INFO("max error at control points: operator() " << worst_op << " px, map() " << worst_map);
  // Results are rounded to float at the end: 1e-6 px plus half an ulp at ~200 px (7.6e-6).
  CHECK(worst_op < 1e-6 + 7.7e-6);
  CHECK(worst_map < 1e-6 + 7.7e-6);
}

TEST_CASE("TPS map() agrees with operator() at every pixel", "[tps]") {
  const auto src = scattered(49, 3), dst = perturbed(src, 3, 4);
  const ThinPlateSpline r(src, dst, 10);
  const cv::Size size(194, 244);
  const cv::Mat2f m = r.map(size);
  double worst = 0;
  for (int y = 0; y < size.height; ++y)
    for (int x = 0; x < size.width; ++x) {
      const cv::Point2f q = r(cv::Point2f(float(x), float(y)));
      worst =
          std::max({worst, std::abs(double(m(y, x)[0]) - q.x), std::abs(double(m(y, x)[1]) - q.y)});
    }
  INFO("max |map - operator()| = " << worst << " px");
  CHECK(worst < 5e-5);  // both round to float from double: at most an ulp or so apart

  // Timing (information only; the machine is shared).
  const int reps = 20;
  const auto t0 = std::chrono::steady_clock::now();
  for (int i = 0; i < reps; ++i) (void)r.map(size);
  const double ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count() /
      reps;
  WARN("TPS map 194x244, 49 points: " << ms << " ms");
}

TEST_CASE("TPS map() on a coarse grid stays close to the exact map, borders included", "[tps]") {
  // Fiducial motion of a few px, noisy, and the paper's lambda (measured here: mean 0.03 px,
  // max 0.86 px next to a control point, border max 0.04 px; 0.27 ms against ~3 ms exact).
  const auto src = scattered(49, 5), dst = perturbed(src, 3, 6);
  const ThinPlateSpline r(src, dst, 10);
  const cv::Size size(194, 244);
  const cv::Mat2f exact = r.map(size);
  const cv::Mat2f coarse = r.map(size, 4);
  REQUIRE(coarse.size() == size);
  double sum = 0, worst = 0, worst_border = 0;
  for (int y = 0; y < size.height; ++y)
    for (int x = 0; x < size.width; ++x) {
      const double e = cv::norm(coarse(y, x) - exact(y, x));
      sum += e;
      worst = std::max(worst, e);
      if (x == 0 || y == 0 || x == size.width - 1 || y == size.height - 1)
        worst_border = std::max(worst_border, e);
    }
  const double mean = sum / size.area();
  INFO("coarse (step 4) vs exact: mean " << mean << " px, max " << worst << " px, border max "
                                         << worst_border << " px");
  // Bilinear interpolation errs by ~step^2 / 8 |r''|: little on average, most next to a
  // control point (phi'' grows like log d there); the border is interpolated, not extrapolated.
  CHECK(mean < 0.05);
  CHECK(worst < 1.0);
  CHECK(worst_border < 0.1);
  // The nodes themselves, the last row and column included, are exact.
  CHECK(cv::norm(coarse(243, 193) - exact(243, 193)) < 1e-4);
  CHECK(cv::norm(coarse(240, 192) - exact(240, 192)) < 1e-4);
}

TEST_CASE("TPS from a factorised system and tabulated nodes: the same maps to the bit", "[tps]") {
  // The driver flow's use: one source (the mean fiducials), a new target every frame.
  const auto src = scattered(49, 11);
  const TpsSystem system(src, 10);
  const cv::Size size(194, 244);
  for (const int step : {1, 4, 7}) {
    const TpsNodes nodes(system, size, step);
    for (const unsigned seed : {1u, 2u, 3u}) {
      const auto dst = perturbed(src, 3, seed);
      const ThinPlateSpline whole(src, dst, 10), factorised(system, dst);
      CHECK(factorised.bending_energy() == whole.bending_energy());
      CHECK(factorised({31.5f, 77.25f}) == whole({31.5f, 77.25f}));
      const cv::Mat2f a = whole.map(size, step), b = factorised.map(nodes);
      REQUIRE(b.size() == size);
      CHECK(cv::norm(a, b, cv::NORM_INF) == 0);
    }
  }
  // Nodes are of their source points only.
  const auto other = scattered(49, 12);
  const TpsNodes theirs(TpsSystem(other, 10), size, 4);
  CHECK_THROWS_AS(ThinPlateSpline(system, perturbed(src, 3, 1)).map(theirs), std::invalid_argument);
  CHECK_THROWS_AS(ThinPlateSpline(system, std::vector<cv::Point2f>(48)), std::invalid_argument);
}

TEST_CASE("TPS: larger lambda lowers the bending energy", "[tps]") {
  const auto src = scattered(49, 5), dst = perturbed(src, 5, 6);
  double prev = std::numeric_limits<double>::infinity();
  double prev_fit = -1;
  for (double lambda : {0.0, 1.0, 10.0, 100.0, 1e3, 1e4, 1e5}) {
    const ThinPlateSpline r(src, dst, lambda);
    const double e = r.bending_energy();
    double fit = 0;
    for (size_t k = 0; k < src.size(); ++k) {
      const cv::Point2f d = r(src[k]) - dst[k];
      fit += d.dot(d);
    }
    INFO("lambda " << lambda << ": energy " << e << ", data term " << fit);
    CHECK(e > 0);
    CHECK(e < prev);        // strictly decreasing (the data is not affine)
    CHECK(fit > prev_fit);  // and the data term grows: the trade-off is real
    prev = e;
    prev_fit = fit;
  }
  // Very large lambda tends to the least-squares affine fit: energy -> 0.
  CHECK(ThinPlateSpline(src, dst, 1e12).bending_energy() <
        1e-6 * ThinPlateSpline(src, dst, 0).bending_energy());
}

TEST_CASE("TPS reproduces an affine map exactly for any lambda", "[tps]") {
  const auto src = scattered(49, 7);
  const auto affine = [](cv::Point2f p) {
    return cv::Point2f(3.5f + 1.1f * p.x - 0.2f * p.y, -7.f + 0.3f * p.x + 0.9f * p.y);
  };
  std::vector<cv::Point2f> dst;
  for (const auto& p : src) dst.push_back(affine(p));
  for (double lambda : {0.0, 10.0, 1e4}) {
    const ThinPlateSpline r(src, dst, lambda);
    CHECK(r.bending_energy() < 1e-9);
    const cv::Mat2f m = r.map({194, 244});
    double worst = 0;
    for (int y = 0; y < m.rows; ++y)
      for (int x = 0; x < m.cols; ++x) {
        const cv::Point2f want = affine({float(x), float(y)});
        worst = std::max(
            {worst, std::abs(double(m(y, x)[0]) - want.x), std::abs(double(m(y, x)[1]) - want.y)});
      }
    INFO("lambda " << lambda << ": max deviation from the affine map " << worst << " px");
    CHECK(worst < 1e-4);
  }
}

TEST_CASE("TPS rejects bad input", "[tps]") {
  const std::vector<cv::Point2f> two = {{0, 0}, {1, 1}};
  CHECK_THROWS_AS(ThinPlateSpline(two, two, 0), std::invalid_argument);
  const std::vector<cv::Point2f> line = {{0, 0}, {1, 2}, {2, 4}, {3, 6}, {10, 20}};
  CHECK_THROWS_AS(ThinPlateSpline(line, line, 0), std::invalid_argument);
  CHECK_THROWS_AS(ThinPlateSpline(line, line, 10), std::invalid_argument);
  const auto src = scattered(10, 9);
  auto shorter = src;
  shorter.pop_back();
  CHECK_THROWS_AS(ThinPlateSpline(src, shorter, 0), std::invalid_argument);
  CHECK_THROWS_AS(ThinPlateSpline(src, src, -1), std::invalid_argument);
  auto dup = src;
  dup[3] = dup[5];
  CHECK_THROWS_AS(ThinPlateSpline(dup, src, 0), std::invalid_argument);
  CHECK_NOTHROW(ThinPlateSpline(dup, src, 10));  // smoothing averages the two targets
  auto nan = src;
  nan[2].x = std::nanf("");
  CHECK_THROWS_AS(ThinPlateSpline(nan, src, 0), std::invalid_argument);
  // A default spline is the identity.
  const ThinPlateSpline id;
  CHECK(id({12.5f, 7.f}) == cv::Point2f(12.5f, 7.f));
}
