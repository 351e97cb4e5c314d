// Lights and relighting (src/texture/lighting, src/texture/relight, the light similarity of
// src/texture/expression_texture) on a synthetic Lambertian collection: the template face
// with a known colour albedo, rendered under known first-order lights.
#include <cmath>

#include <catch2/catch.hpp>
#include <opencv2/imgproc.hpp>

#include "synthetic_face.hpp"
#include "texture/expression_texture.hpp"
#include "texture/lighting.hpp"
#include "texture/relight.hpp"

using namespace persona;
using persona::test::TemplateFixture;

namespace {

// A light as the fit models them (texture/lighting.hpp): ambient `ambient` with its frontal
// part tied to it, and `lateral` of it from `azimuth` degrees (0: +x, 90: up).
Illumination light(double ambient, double lateral, double azimuth) {
  const double a = azimuth * CV_PI / 180;
  return Illumination(static_cast<float>(ambient), static_cast<float>(lateral * std::cos(a)),
                      static_cast<float>(lateral * std::sin(a)),
                      static_cast<float>(LightFitParams{}.frontal_ratio * ambient));
}

struct Lambertian : TemplateFixture {
  // The face is the shape the lights see (lighting_normals).
  cv::Mat3f normals = lighting_normals(shape.depth, grid, LightFitParams{});
  cv::Mat3f albedo;  // BGR, 0-1

  Lambertian() {
    persona::test::grid_texture(grid.size()).convertTo(albedo, CV_32F, 0.8 / 255, 0.2);
  }

  // The face under `l` (BGR, 0-255, attached shadows clamped to black).
  cv::Mat3f render(const Illumination& l) const {
    cv::Mat1f s;
    shading(normals, l, s);
    s = cv::max(s, 0);
    cv::Mat3f out(grid.size());
    for (int y = 0; y < out.rows; ++y)
      for (int x = 0; x < out.cols; ++x) out(y, x) = albedo(y, x) * (230 * s(y, x));
    return out;
  }

  // A model of the face: its true shape and gray albedo, photos under `lights`, all with
  // the same expression (the template's landmarks).
  PersonaModel model(const std::vector<Illumination>& lights) const {
    PersonaModel m;
    m.grid = grid;
    m.mask = shape.mask;
    m.mean_depth = shape.depth;
    m.albedo = luma(albedo);
    m.mean_fiducials = template_landmarks(face, grid);
    for (const Illumination& l : lights) {
      AlignedPhoto p;
      render(l).convertTo(p.texture, CV_8U);
      p.visible = cv::Mat1b(grid.size(), 255);
      p.fiducials = m.mean_fiducials;
      m.photos.push_back(p);
    }
    return m;
  }
};

// The photo collection's lights: frontal, and from all round at two strengths.
std::vector<Illumination> collection_lights() {
  std::vector<Illumination> l{light(0.6, 0, 0)};
  for (int a = 0; a < 360; a += 45) l.push_back(light(0.6, 0.25, a));
  for (int a = 20; a < 360; a += 90) l.push_back(light(0.6, 0.12, a));
  return l;
}

// PSNR over the mask after the best gain (the composite's colour match sets the level).
double gained_psnr(const cv::Mat3f& a, const cv::Mat3f& truth, const cv::Mat1b& mask) {
  double ab = 0, aa = 0;
  for (int y = 0; y < a.rows; ++y)
    for (int x = 0; x < a.cols; ++x)
      if (mask(y, x)) {
        ab += a(y, x).dot(truth(y, x));
        aa += a(y, x).dot(a(y, x));
      }
  const cv::Mat3f gained = a * (ab / aa);
  const double mse = cv::norm(gained, truth, cv::NORM_L2SQR, mask) / (3 * cv::countNonZero(mask));
  return 10 * std::log10(255.0 * 255.0 / mse);
}

TextureParams exact(double light_sigma) {
  TextureParams p;
  p.smoothing = 0;
  p.visibility_erode_px = 0;
  p.light_sigma = light_sigma;
  return p;
}

}  // namespace

TEST_CASE("lighting: a Lambertian face's light is recovered", "[relight]") {
  const Lambertian f;
  for (const Illumination& l : {light(0.6, 0, 0), light(0.5, 0.4, 120), light(0.7, 0.2, 300)}) {
    const cv::Mat3f img = f.render(l);
    const std::optional<Illumination> got =
        estimate_light(luma(img), f.shape.mask, luma(f.albedo), f.normals);
    REQUIRE(got);
    // In the image's gray levels per unit albedo: 230 l (the clamped rim is left out as shadow).
    CHECK(cv::norm(*got - l * 230.f) < 0.01 * cv::norm(l * 230.f));
  }
  // A flat face cannot tell direction from ambient.
  const cv::Mat3f flat(f.grid.size(), cv::Vec3f(0, 0, 1));
  CHECK_FALSE(estimate_light(cv::Mat1f(f.grid.size(), 100.f), f.shape.mask, luma(f.albedo), flat));
}

TEST_CASE("lighting: the similarity ignores exposure and albedo scale", "[relight]") {
  const Illumination a = light(0.6, 0.3, 0);
  CHECK(light_similarity(a, a * 3.f, 0.1) == Approx(1));
  CHECK(light_similarity(a, light(0.6, 0.3, 180), 0.1) < 1e-3);
  CHECK(light_similarity(a, light(0.6, 0.35, 0), 0.1) >
        light_similarity(a, light(0.6, 0.45, 0), 0.1));
}

TEST_CASE("texture: light_sigma off is the paper's eq. 3 to the bit", "[relight][texture]") {
  const Lambertian f;
  const PersonaModel m = f.model(collection_lights());
  const std::vector<cv::Point2f> target = fiducials49(m.mean_fiducials);
  ExpressionTexture off(m, exact(0));
  const cv::Mat3f paper = off.synthesize(target).clone();
  CHECK(cv::norm(off.synthesize(target, light(0.6, 0.3, 180)), paper, cv::NORM_INF) == 0);
  // On, without a driver light, the weights are eq. 3's too.
  ExpressionTexture on(m, exact(0.2));
  CHECK(cv::norm(on.synthesize(target), paper, cv::NORM_INF) == 0);
}

TEST_CASE("relight: the texture made for a light is nearer its true rendering", "[relight]") {
  const Lambertian f;
  const PersonaModel m = f.model(collection_lights());
  const std::vector<cv::Point2f> target = fiducials49(m.mean_fiducials);
  RelightParams rp;
  rp.smoothing = 0;
  for (const Illumination& L :
       {light(0.55, 0.35, 160), light(0.6, 0.3, 250), light(0.65, 0.15, 10)}) {
    const cv::Mat3f truth = f.render(L);
    ExpressionTexture paper(m, exact(0)), lit(m, exact(0.2));
    const cv::Mat3f unrelit = paper.synthesize(target).clone();
    const cv::Mat3f similar = lit.synthesize(target, L).clone();
    Relighting relight(m, rp);
    cv::Mat3f shaded, both;
    relight.apply(unrelit, {}, L, {}, shaded);
    relight.apply(similar, {}, L, {}, both);
    const double p0 = gained_psnr(unrelit, truth, m.mask);
    const double p_similar = gained_psnr(similar, truth, m.mask);
    const double p_shaded = gained_psnr(shaded, truth, m.mask);
    const double p_both = gained_psnr(both, truth, m.mask);
    INFO("unrelit " << p0 << " dB, light similarity " << p_similar << ", shading ratio " << p_shaded
                    << ", both " << p_both);
    CHECK(p_similar > p0);
    CHECK(p_shaded > p0 + 3);
    CHECK(p_both > p0 + 3);
  }
}

TEST_CASE("relight: a turned face is shaded by its turned normals", "[relight]") {
  const Lambertian f;
  const Illumination own = light(0.6, 0, 0), driver = light(0.5, 0.4, 0);
  PersonaModel m = f.model({own});
  // The displacement that turns the face by 20 degrees about the vertical axis: its
  // normals turn with it, and the ratio is the driver's shading of the turned normals
  // over the texture's own of the mean's.
  const double t = 20 * CV_PI / 180;
  const cv::Matx33f R(float(std::cos(t)), 0, float(std::sin(t)), 0, 1, 0, float(-std::sin(t)), 0,
                      float(std::cos(t)));
  cv::Mat3f displacement(f.grid.size());
  for (int y = 0; y < f.grid.height; ++y)
    for (int x = 0; x < f.grid.width; ++x) {
      const cv::Point3f p = f.grid.point(float(x), float(y), f.shape.depth(y, x));
      const cv::Vec3f v(p.x, p.y, p.z);
      displacement(y, x) = R * v - v;
    }
  RelightParams rp;
  rp.smoothing = 0;
  rp.max_ratio = 10;
  rp.fit.model_albedo = true;  // the texture's own light exactly: the test is of the normals
  Relighting relight(m, rp);
  cv::Mat3f texture, out;
  f.render(own).convertTo(texture, CV_32F);
  relight.apply(texture, {}, driver, displacement, out);
  REQUIRE(relight.texture_light());
  // The expected ratio up to the scale that keeps the mean shading, compared where the
  // mask's feather and the smoothing's borders do not reach: 99 % within 1 % (the shading is
  // computed on the grid halved).
  cv::Mat1b inner;
  cv::erode(f.shape.mask, inner, cv::Mat(), {-1, -1}, 12);
  cv::Mat1f expected(f.grid.size(), 1.f);
  for (int y = 0; y < f.grid.height; ++y)
    for (int x = 0; x < f.grid.width; ++x)
      if (inner(y, x)) {
        const cv::Vec3f n = f.normals(y, x), turned = R * n;
        const float s_own = own[0] + own[1] * n[0] + own[2] * n[1] + own[3] * n[2];
        const float s_lit =
            driver[0] + driver[1] * turned[0] + driver[2] * turned[1] + driver[3] * turned[2];
        expected(y, x) = s_lit / s_own;
      }
  const double scale = cv::mean(relight.ratio(), inner)[0] / cv::mean(expected, inner)[0];
  int within = 0;
  for (int y = 0; y < f.grid.height; ++y)
    for (int x = 0; x < f.grid.width; ++x)
      if (inner(y, x) &&
          std::abs(relight.ratio()(y, x) - scale * expected(y, x)) < 0.01 * scale * expected(y, x))
        ++within;
  CHECK(within >= 0.99 * cv::countNonZero(inner));
  // No step at the face's edge: the ratio just outside the mask is the ratio just inside.
  cv::Mat1b grown, shrunk;
  cv::dilate(f.shape.mask, grown, cv::Mat(), {-1, -1}, 2);
  cv::erode(f.shape.mask, shrunk, cv::Mat(), {-1, -1}, 2);
  const double out_ring = cv::mean(relight.ratio(), grown & ~f.shape.mask)[0];
  const double in_ring = cv::mean(relight.ratio(), f.shape.mask & ~shrunk)[0];
  CHECK(std::abs(out_ring - in_ring) < 0.02 * in_ring);
  // The face turned towards the light (from +x): brighter than on the mean mesh, whose mean
  // shading the scale keeps (about 1.15 at the face's centre).
  CHECK(cv::mean(relight.ratio(), inner)[0] > 1.05);
  CHECK(cv::norm(out, texture, cv::NORM_INF) > 0);
}
