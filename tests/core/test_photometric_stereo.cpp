// Photometric stereo on the rank-4 subspace ([14]) on rendered Lambertian stacks with known
// normals: the template's depth map and a sphere.
//
// What is tested, honestly: the ambiguity is resolved against a prior that is NOT the truth
// but agrees with it only in the large: the true surface plus smooth bumps (4 % of the depth
// range: 0.4 cm on the face) that
// vanish towards the mask boundary (where the prior is also the integration's Dirichlet
// boundary), with no albedo (rho comes from the images). A global 4 x 4 transform cannot
// turn the prior's local bumps into the truth, so recovering the true normals to < 3 deg
// (while the prior itself is off by more) shows they come from the shading. A depth-scaled
// prior would NOT be recoverable: that is the generalised bas-relief ambiguity, which only
// the prior can fix.
#include <chrono>
#include <cmath>
#include <random>

#include <catch2/catch.hpp>
#include <opencv2/imgproc.hpp>

#include "config/config.hpp"
#include "face/canonical.hpp"
#include "face/face_template.hpp"
#include "math/normal_integration.hpp"
#include "math/photometric_stereo.hpp"

using namespace persona;

namespace {

struct Scene {
  CanonicalGrid grid;
  cv::Mat1f depth;  // truth
  cv::Mat1b mask;
};

Scene template_scene() {
  const FaceTemplate t = load_face_template(data_dir() / "template");
  Scene s;
  s.grid = CanonicalGrid::from_config(Config::load_default(), t);
  const FaceShape shape = template_shape(t, s.grid);
  s.depth = shape.depth;
  s.mask = shape.mask;
  return s;
}

Scene sphere_scene() {
  Scene s;             // default 194 x 244 grid at 12 px/cm
  const double R = 7;  // cm
  s.depth = cv::Mat1f(s.grid.size(), 0.f);
  s.mask = cv::Mat1b(s.grid.size(), uchar(0));
  for (int v = 0; v < s.grid.height; ++v)
    for (int u = 0; u < s.grid.width; ++u) {
      const cv::Point3f p = s.grid.point(float(u), float(v), 0);
      const double r2 = p.x * p.x + p.y * p.y;
      s.depth(v, u) = static_cast<float>(std::sqrt(std::max(0.0, R * R - r2)));
      if (r2 < 0.9 * 0.9 * R * R) s.mask(v, u) = 255;  // leave out the grazing rim
    }
  return s;
}

// Smooth bumps (cm), faded to 0 over the 12 px inside the mask boundary.
cv::Mat1f tapered_bumps(const Scene& s, double amplitude, unsigned seed) {
  std::mt19937 rng(seed);
  cv::Mat1f noise(s.grid.size());
  cv::randn(noise, 0, 1);
  cv::Mat1f smooth;
  cv::GaussianBlur(noise, smooth, {0, 0}, 10);
  double lo, hi;
  cv::minMaxLoc(smooth, &lo, &hi);
  smooth *= amplitude / std::max(std::abs(lo), std::abs(hi));
  cv::Mat1f dist;
  cv::distanceTransform(s.mask, dist, cv::DIST_L2, 5);
  for (int y = 0; y < dist.rows; ++y)
    for (int x = 0; x < dist.cols; ++x) {
      const float t = std::min(1.f, dist(y, x) / 12.f);
      smooth(y, x) *= t * t * (3 - 2 * t);
    }
  return smooth;
}

// Textured albedo in (0.35, 0.95): stripes, blotches and fine noise.
cv::Mat1f albedo_texture(cv::Size size, unsigned seed) {
  cv::Mat1f blotch(size), fine(size);
  cv::theRNG().state = seed;
  cv::randu(blotch, 0, 1);
  cv::GaussianBlur(blotch, blotch, {0, 0}, 6);
  cv::normalize(blotch, blotch, 0, 1, cv::NORM_MINMAX);
  cv::randu(fine, 0, 1);
  cv::Mat1f a(size);
  for (int y = 0; y < size.height; ++y)
    for (int x = 0; x < size.width; ++x)
      a(y, x) = 0.35f + 0.3f * blotch(y, x) +
                0.15f * (0.5f + 0.5f * std::sin(x * 0.3f + y * 0.1f)) + 0.15f * fine(y, x);
  return a;
}

struct Light {
  cv::Vec3f dir;
  float ambient;
};

std::vector<Light> random_lights(int n, double max_angle_deg, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> az(0, 2 * CV_PI),
      c(std::cos(max_angle_deg * CV_PI / 180), 1), amb(0.0, 0.05), strength(0.8, 1.0);
  std::vector<Light> out;
  for (int i = 0; i < n; ++i) {
    const double z = c(rng), r = std::sqrt(1 - z * z), a = az(rng), k = strength(rng);
    out.push_back({cv::Vec3f(float(k * r * std::cos(a)), float(k * r * std::sin(a)), float(k * z)),
                   float(amb(rng))});
  }
  return out;
}

// I = 230 rho (ambient + max(0, l . n)) + noise, clamped to 0..255 like a photo.
std::vector<cv::Mat1f> render(const cv::Mat3f& normals, const cv::Mat1f& albedo,
                              const std::vector<Light>& lights, double noise, unsigned seed) {
  std::vector<cv::Mat1f> out;
  cv::theRNG().state = seed;
  for (const auto& l : lights) {
    cv::Mat1f img(normals.size()), nz(normals.size());
    cv::randn(nz, 0, noise);
    for (int y = 0; y < img.rows; ++y)
      for (int x = 0; x < img.cols; ++x) {
        const float shade = l.ambient + std::max(0.f, l.dir.dot(normals(y, x)));
        img(y, x) = std::clamp(230.f * albedo(y, x) * shade + nz(y, x), 0.f, 255.f);
      }
    out.push_back(img);
  }
  return out;
}

double mean_angle_deg(const cv::Mat3f& a, const cv::Mat3f& b, const cv::Mat1b& mask) {
  double s = 0;
  int n = 0;
  for (int y = 0; y < a.rows; ++y)
    for (int x = 0; x < a.cols; ++x)
      if (mask(y, x)) {
        const double c = std::clamp(
            double(a(y, x).dot(b(y, x))) / (cv::norm(a(y, x)) * cv::norm(b(y, x))), -1.0, 1.0);
        s += std::acos(c) * 180 / CV_PI, ++n;
      }
  return s / n;
}

double rms_in(const cv::Mat1f& a, const cv::Mat1f& b, const cv::Mat1b& m) {
  double s = 0;
  int n = 0;
  for (int y = 0; y < a.rows; ++y)
    for (int x = 0; x < a.cols; ++x)
      if (m(y, x)) s += std::pow(double(a(y, x)) - b(y, x), 2), ++n;
  return std::sqrt(s / n);
}

// bump_cm: amplitude of the prior's error, ~4 % of the surface's depth range.
void check_recovery(const Scene& s, const char* name, double bump_cm) {
  const cv::Mat3f truth = shape_normals(s.depth, s.grid);
  const cv::Mat1f prior_depth = s.depth + tapered_bumps(s, bump_cm, 3);
  const cv::Mat3f prior = shape_normals(prior_depth, s.grid);
  const cv::Mat1f albedo = albedo_texture(s.grid.size(), 5);
  const auto images = render(truth, albedo, random_lights(16, 50, 7), 0.5, 9);

  const auto t0 = std::chrono::steady_clock::now();
  const PhotometricStereoResult r = photometric_stereo(images, s.mask, prior, {});
  const double ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  const double err = mean_angle_deg(r.normals, truth, s.mask);
  const double prior_err = mean_angle_deg(prior, truth, s.mask);

  const cv::Mat1f z = integrate_normals(r.normals, s.mask, prior_depth, 0, s.grid);
  double lo, hi;
  cv::minMaxLoc(s.depth, &lo, &hi, nullptr, nullptr, s.mask);
  const double rms = rms_in(z, s.depth, s.mask), prior_rms = rms_in(prior_depth, s.depth, s.mask);

  // Albedo is relative: compare after normalising both to mean 1 over the mask.
  const cv::Scalar mr = cv::mean(r.albedo, s.mask), mt = cv::mean(albedo, s.mask);
  const cv::Mat1f ar = r.albedo / mr[0], at = albedo / mt[0];
  const double albedo_rms = rms_in(ar, at, s.mask);

  WARN(name << ": " << cv::countNonZero(s.mask) << " px, 16 lights: PS " << ms << " ms; normals "
            << err << " deg (prior " << prior_err << " deg); depth RMS " << rms / (hi - lo) * 100
            << " % of range " << hi - lo << " cm (prior " << prior_rms / (hi - lo) * 100
            << " %); relative albedo RMS " << albedo_rms << "; conditioning " << r.conditioning);
  CHECK(err < 3);
  CHECK(prior_err > 2 * err);  // the result is not just the prior
  CHECK(rms < 0.02 * (hi - lo));
  CHECK(albedo_rms < 0.05);
  CHECK(r.lights.rows() == 16);
  CHECK(r.singular_values.size() == 16);
  // Outside the mask: the prior, untouched.
  cv::Mat diff;
  cv::absdiff(r.normals, prior, diff);
  CHECK(cv::norm(diff, cv::NORM_INF, ~s.mask) == 0);
}

}  // namespace

TEST_CASE("photometric stereo recovers the template face", "[photometric_stereo]") {
  check_recovery(template_scene(), "template", 0.4);  // range 10 cm
}

TEST_CASE("photometric stereo recovers a sphere", "[photometric_stereo]") {
  check_recovery(sphere_scene(), "sphere", 0.16);  // range 3.9 cm
}

TEST_CASE("photometric stereo: one-session lighting is detected as ill-conditioned",
          "[photometric_stereo]") {
  const Scene s = template_scene();
  const cv::Mat3f truth = shape_normals(s.depth, s.grid);
  const cv::Mat1f albedo = albedo_texture(s.grid.size(), 5);
  const auto well = render(truth, albedo, random_lights(16, 50, 7), 0.5, 9);
  const auto flat = render(truth, albedo, random_lights(16, 3, 7), 0.5, 9);  // all ~frontal
  const auto rw = photometric_stereo(well, s.mask, truth, {});
  const auto rf = photometric_stereo(flat, s.mask, truth, {});
  const double cw = rw.conditioning, cf = rf.conditioning;
  INFO("conditioning sigma4/sigma1: well lit " << cw << ", one session " << cf);
  CHECK(cw > 0.05);
  CHECK(cf < 0.1 * cw);
}

TEST_CASE("photometric stereo rejects bad input", "[photometric_stereo]") {
  const cv::Mat1b mask(20, 20, uchar(255));
  const cv::Mat3f prior(20, 20, cv::Vec3f(0, 0, 1));
  std::vector<cv::Mat1f> three(3, cv::Mat1f(20, 20, 100.f));
  CHECK_THROWS_AS(photometric_stereo(three, mask, prior, {}), std::invalid_argument);
  std::vector<cv::Mat1f> odd(5, cv::Mat1f(20, 20, 100.f));
  odd[2] = cv::Mat1f(10, 20, 100.f);
  CHECK_THROWS_AS(photometric_stereo(odd, mask, prior, {}), std::invalid_argument);
  std::vector<cv::Mat1f> dark(6, cv::Mat1f(20, 20, 1.f));  // all shadow
  CHECK_THROWS_AS(photometric_stereo(dark, mask, prior, {}), std::invalid_argument);
}
