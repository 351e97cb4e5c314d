#include <catch2/catch.hpp>

#include <random>

#include <opencv2/imgproc.hpp>

#include "face/landmarks.hpp"
#include "flow/driver_flow.hpp"
#include "geometry/warp.hpp"
#include "math/simd_dispatch.hpp"
#include "math/tps.hpp"
#include "synthetic_face.hpp"
#include "tests/support/maps.hpp"
#include "transfer/correspondence.hpp"

using namespace persona;

namespace {

/// The template as a driver model whose appearance subspace is exactly its Lambertian
/// lighting space: albedo x [1, nx, ny, nz], orthonormalised over the face.
struct SyntheticDriver {
  test::TemplateFixture T;
  PersonaModel model;
  cv::Mat1f albedo;

  SyntheticDriver() {
    model.grid = T.grid;
    model.mask = T.shape.mask;
    model.mean_depth = T.shape.depth;
    model.mean_fiducials = T.frontal.landmarks;
    cv::Mat1b gray;
    cv::cvtColor(test::grid_texture(T.grid.size()), gray, cv::COLOR_BGR2GRAY);
    gray.convertTo(albedo, CV_32F, 1.0 / 255);
    const int n = T.grid.width * T.grid.height;
    cv::Mat1f B(4, n, 0.f);
    for (int y = 0; y < T.grid.height; ++y)
      for (int x = 0; x < T.grid.width; ++x) {
        if (!T.shape.mask(y, x)) continue;
        const cv::Vec3f nv = T.frontal.normals(y, x);
        const float a = albedo(y, x);
        const float v[4] = {a, a * nv[0], a * nv[1], a * nv[2]};
        for (int r = 0; r < 4; ++r) B(r, y * T.grid.width + x) = v[r];
      }
    // Gram-Schmidt over the rows.
    for (int r = 0; r < 4; ++r) {
      for (int q = 0; q < r; ++q) B.row(r) -= B.row(q).dot(B.row(r)) * B.row(q);
      B.row(r) /= cv::norm(B.row(r));
    }
    model.appearance_basis = B;
  }

  /// The face under a directional light (plus ambient), 0-255.
  cv::Mat1f lit(const cv::Vec3f& light, float ambient) const {
    cv::Mat1f img(T.grid.size(), 0.f);
    for (int y = 0; y < img.rows; ++y)
      for (int x = 0; x < img.cols; ++x)
        img(y, x) =
            255 * albedo(y, x) * (ambient + std::max(0.f, light.dot(T.frontal.normals(y, x))));
    return img;
  }
};

cv::Mat2f smooth_warp(cv::Size size, cv::Point2f centre, cv::Vec2f amplitude, float sigma) {
  cv::Mat2f d(size);
  for (int y = 0; y < size.height; ++y)
    for (int x = 0; x < size.width; ++x) {
      const float r2 = (x - centre.x) * (x - centre.x) + (y - centre.y) * (y - centre.y);
      d(y, x) = amplitude * std::exp(-r2 / (2 * sigma * sigma));
    }
  return d;
}

/// Where an image warped by g (image(y) = source(y + g(y))) shows the source's point F: y
/// with y + g(y) = F, by fixed-point iteration.
cv::Point2f shown_at(cv::Point2f F, const cv::Mat2f& g) {
  cv::Point2f y = F;
  for (int it = 0; it < 20; ++it) {
    const cv::Vec2f gy = g(cv::Point(cvRound(y.x), cvRound(y.y)));
    y = F - cv::Point2f(gy[0], gy[1]);
  }
  return y;
}

}  // namespace

TEST_CASE("driver flow: a frontalized face warped by a known smooth field is recovered",
          "[driver_flow]") {
  SyntheticDriver S;
  DriverFlow flow(S.model, DriverFlowParams::from_config(S.T.config));
  const cv::Mat1f lit = S.lit(cv::normalize(cv::Vec3f(0.3f, 0.4f, 1.f)), 0.25f);
  // The frame: an expression moving the mouth region down and aside by up to 3 px (the
  // fiducials see it), and a cheek bulging by 0.9 px where no fiducial is (only the dense
  // flow can see that).
  const cv::Size size = S.T.grid.size();
  const cv::Point2f cheek(S.T.grid.origin_u + 4.5 * S.T.grid.px_per_cm,
                          S.T.frontal.landmarks[30].y);
  const cv::Mat2f g = smooth_warp(size, S.T.frontal.landmarks[62], {1.5f, 3.f}, 20.f) +
                      smooth_warp(size, cheek, {0.6f, -0.67f}, 12.f);
  cv::Mat1f frontal;
  cv::remap(lit, frontal, map_from_displacement(g), cv::noArray(), cv::INTER_CUBIC,
            cv::BORDER_REPLICATE);
  const cv::Mat1b visible = S.T.shape.mask.clone();
  // The initial flow, as the pipeline makes it: the TPS from the mean fiducials to where the
  // frame shows them (y with y + g(y) = F, by fixed-point iteration).
  std::vector<cv::Point2f> mean, now;
  for (int i : kFiducialIndices) {
    mean.push_back(S.T.frontal.landmarks[i]);
    now.push_back(shown_at(S.T.frontal.landmarks[i], g));
  }
  const cv::Mat2f init = displacement_from_map(ThinPlateSpline(mean, now, 10.0).map(size));
  const cv::Mat2f w = flow.flow(frontal, visible, init);
  // projection(x) ~ frontal(x + w(x)) = lit(x + w + g(x + w)): the residual w + g(x + w).
  cv::Mat2f g_at;
  cv::remap(g, g_at, map_from_displacement(w), cv::noArray(), cv::INTER_LINEAR,
            cv::BORDER_REPLICATE);
  cv::Mat1b inner;
  cv::erode(S.T.shape.mask, inner, cv::Mat(), cv::Point(-1, -1), 8);
  double err = 0, before = 0, init_err = 0;
  int n = 0;
  cv::Mat2f g_init;
  cv::remap(g, g_init, map_from_displacement(init), cv::noArray(), cv::INTER_LINEAR,
            cv::BORDER_REPLICATE);
  for (int y = 0; y < size.height; ++y)
    for (int x = 0; x < size.width; ++x)
      if (inner(y, x) && cv::norm(g(y, x)) > 0.5)  // where the face moves
        err += cv::norm(w(y, x) + g_at(y, x)), before += cv::norm(g(y, x)), ++n,
            init_err += cv::norm(init(y, x) + g_init(y, x));
  INFO("mean error " << err / n << " px (the fiducials' TPS alone: " << init_err / n
                     << " px) of a mean motion of " << before / n << " px over " << n << " px");
  CHECK(err < init_err);  // the dense flow refines what the fiducials say
  CHECK(n > 1500);
  CHECK(err / n < 0.5);
  CHECK(before / n > 1.0);
}

TEST_CASE("driver flow: lips that part move with their fiducials, not back together",
          "[driver_flow]") {
  // The frame: the mouth opens, the lips 3 px up and down from the line where the mean's meet
  // with a dark interior between (what the mean expression does not show). The fiducials see
  // it; brightness constancy cannot, and a smooth flow pulls the parting lips together.
  SyntheticDriver S;
  const cv::Size size = S.T.grid.size();
  const auto& F = S.T.frontal.landmarks;
  const float line = (F[62].y + F[66].y) / 2, left = F[48].x, right = F[54].x, open = 3;
  cv::Mat2f g(size, cv::Vec2f(0, 0));  // frame(x) = lit(x + g(x))
  cv::Mat1b gap(size, uchar(0));
  for (int y = 0; y < size.height; ++y)
    for (int x = 0; x < size.width; ++x) {
      const float along = x < left ? left - x : x > right ? x - right : 0;
      const float fade = std::exp(-along * along / 50), dy = y - line;
      const float reach = std::exp(-std::max(0.f, std::abs(dy) - open) / 12);
      if (std::abs(dy) < open * fade) gap(y, x) = 255;
      g(y, x) = {0, (dy < 0 ? open : -open) * fade * reach};
    }
  const cv::Mat1f lit = S.lit(cv::normalize(cv::Vec3f(0.3f, 0.4f, 1.f)), 0.25f);
  cv::Mat1f frontal;
  cv::remap(lit, frontal, map_from_displacement(g), cv::noArray(), cv::INTER_CUBIC,
            cv::BORDER_REPLICATE);
  frontal.setTo(20, gap);
  // The fiducials where the frame shows them: the lips' 3 px up or down.
  std::vector<cv::Point2f> mean, now;
  for (int i : kFiducialIndices) {
    mean.push_back(F[i]);
    now.push_back(shown_at(F[i], g));
  }
  const cv::Mat2f init = displacement_from_map(ThinPlateSpline(mean, now, 10.0).map(size));
  // The opening the flow gives the inner lips, against the fiducials' TPS's.
  const auto opening = [&](const cv::Mat2f& w) {
    return w(cv::Point(cvRound(F[66].x), cvRound(F[66].y)))[1] -
           w(cv::Point(cvRound(F[62].x), cvRound(F[62].y)))[1];
  };
  DriverFlowParams params = DriverFlowParams::from_config(S.T.config);
  const double fiducials = opening(init);
  const double flow = opening(DriverFlow(S.model, params).flow(frontal, S.T.shape.mask, init));
  params.mouth_margin_px = -1;  // the dense flow refines the lips too
  const double refined = opening(DriverFlow(S.model, params).flow(frontal, S.T.shape.mask, init));
  INFO("inner lips' opening: fiducials' TPS " << fiducials << " px, the flow " << flow
                                              << " px, refined there too " << refined << " px");
  CHECK(fiducials > open);  // the TPS's smoothing (lambda 10) keeps two thirds of 2 x open
  CHECK(std::abs(flow - fiducials) < 0.02 * fiducials);
  CHECK(refined < fiducials - 0.5);  // what the lips lost before
}

TEST_CASE("driver flow: a change of light alone gives near-zero flow", "[driver_flow]") {
  SyntheticDriver S;
  DriverFlow flow(S.model, DriverFlowParams::from_config(S.T.config));
  const cv::Size size = S.T.grid.size();
  cv::Mat1b inner;
  cv::erode(S.T.shape.mask, inner, cv::Mat(), cv::Point(-1, -1), 8);
  for (const cv::Vec3f& light : {cv::Vec3f(-0.6f, 0.2f, 1.f), cv::Vec3f(0.5f, -0.5f, 1.f)}) {
    const cv::Mat1f frontal = S.lit(cv::normalize(light), 0.2f);
    // The rank-4 relighting reproduces this light but for its attached shadows
    // (max(0, l.n) is outside the linear model): ~2-3 % of the image...
    const cv::Mat1f relit = relight(frontal, S.T.shape.mask, S.model);
    const double rel =
        cv::norm(relit, frontal, cv::NORM_L2, inner) / cv::norm(frontal, cv::NORM_L2, inner);
    INFO("relit relative error " << rel);
    CHECK(rel < 0.03);
    // ...so the flow sees no motion.
    const cv::Mat2f w = flow.flow(frontal, S.T.shape.mask, cv::Mat2f::zeros(size));
    double mean = 0;
    int n = 0;
    for (int y = 0; y < size.height; ++y)
      for (int x = 0; x < size.width; ++x)
        if (inner(y, x)) mean += cv::norm(w(y, x)), ++n;
    INFO("light " << light << ": mean flow " << mean / n << " px");
    CHECK(mean / n < 0.1);
  }
}

TEST_CASE("driver flow: the AVX2 relighting sums give the generic loop's fit", "[driver_flow]") {
  if (!cpu_has_avx2_fma()) {
    WARN("no AVX2 + FMA here: only the generic loop runs, nothing to compare");
    return;
  }
  SyntheticDriver S;
  const cv::Mat1f frontal = S.lit(cv::normalize(cv::Vec3f(-0.5f, 0.3f, 1.f)), 0.2f);
  // The frame saw the face but for its left third (a turned head), so that the seen mask
  // cuts through the eight-pixel blocks.
  cv::Mat1b visible = S.T.shape.mask.clone();
  visible(cv::Rect(0, 0, visible.cols / 3 + 1, visible.rows)).setTo(0);
  const cv::Mat1f vector = relight(frontal, visible, S.model, true);
  const cv::Mat1f generic = relight(frontal, visible, S.model, false);
  const double diff = cv::norm(vector, generic, cv::NORM_INF);
  INFO("max difference " << diff << " gray levels");
  CHECK(diff < 1e-3);
  CHECK(cv::norm(generic, frontal, cv::NORM_INF, S.T.shape.mask) > 1);  // it did relight
}

TEST_CASE("driver flow: a grid flow lifts onto the mean mesh", "[driver_flow]") {
  test::TemplateFixture T;
  cv::Mat2f f(T.grid.size(), cv::Vec2f(0, 0));
  f(150, 97) = {2.f, -3.f};
  const cv::Mat3f d = lift_flow(f, T.shape.depth, T.grid);
  const float s = static_cast<float>(T.grid.px_per_cm);
  CHECK(d(150, 97)[0] == Approx(2.f / s));
  CHECK(d(150, 97)[1] == Approx(3.f / s));  // rows grow downwards, y upwards
  CHECK(d(150, 97)[2] == Approx(sample_depth(T.shape.depth, {99, 147}) - T.shape.depth(150, 97)));
  CHECK(cv::norm(d(100, 50)) == 0);
}

TEST_CASE("driver flow: the AVX2 lift and refinement limit give the generic loops' results",
          "[driver_flow]") {
  if (!cpu_has_avx2_fma()) {
    WARN("no AVX2 here: only the generic loops run, nothing to compare");
    return;
  }
  test::TemplateFixture T;
  const cv::Size size = T.grid.size();
  // Flows up to 8 px, so that lookups leave the grid and are clamped at every border.
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> px(-8.f, 8.f), unit(0.f, 1.f);
  cv::Mat2f flow(size), init(size);
  cv::Mat1f weight(size);
  cv::Mat1b visible(size);
  for (int y = 0; y < size.height; ++y)
    for (int x = 0; x < size.width; ++x) {
      flow(y, x) = {px(rng), px(rng)};
      init(y, x) = flow(y, x) + cv::Vec2f(px(rng), px(rng)) * (unit(rng) < 0.5f ? 0.1f : 1.f);
      weight(y, x) = unit(rng);
      visible(y, x) = unit(rng) < 0.8f ? 255 : 0;
    }
  const cv::Mat3f lifted = lift_flow(flow, T.shape.depth, T.grid, true);
  const cv::Mat3f lifted_generic = lift_flow(flow, T.shape.depth, T.grid, false);
  CHECK(cv::norm(lifted, lifted_generic, cv::NORM_INF) == 0);
  CHECK(cv::norm(lifted_generic, cv::NORM_INF) > 0.5);  // it lifted something

  cv::Mat2f limited = flow.clone(), limited_generic = flow.clone();
  limit_refinement(limited, init, visible, weight, 1.f, true);
  limit_refinement(limited_generic, init, visible, weight, 1.f, false);
  CHECK(cv::norm(limited, limited_generic, cv::NORM_INF) == 0);
  // Every departure within the cap, and none where the frame did not see.
  int too_far = 0, unseen_moved = 0, capped = 0;
  for (int y = 0; y < size.height; ++y)
    for (int x = 0; x < size.width; ++x) {
      const double d = cv::norm(limited_generic(y, x) - init(y, x));
      too_far += d > weight(y, x) + 1e-5;
      unseen_moved += !visible(y, x) && d != 0;
      capped += visible(y, x) && cv::norm(flow(y, x) - init(y, x)) > 1 &&
                std::abs(d - weight(y, x)) < 1e-5;
    }
  CHECK(too_far == 0);
  CHECK(unseen_moved == 0);
  CHECK(capped > size.area() / 4);
}

TEST_CASE("correspondence: a puppet that is the driver with a wider mouth, under another light",
          "[correspondence]") {
  SyntheticDriver S;
  const cv::Size size = S.T.grid.size();
  PersonaModel driver = S.model, puppet = S.model;
  cv::Mat1f d_avg = S.lit(cv::normalize(cv::Vec3f(0.2f, 0.3f, 1.f)), 0.3f);
  cv::Mat1f p_lit = S.lit(cv::normalize(cv::Vec3f(-0.4f, 0.1f, 1.f)), 0.2f);
  // The puppet's features sit 2 px further out around the mouth: puppet(x') = lit(x' + g(x')).
  const cv::Point2f mouth = S.T.frontal.landmarks[62];
  cv::Mat2f g(size);
  for (int y = 0; y < size.height; ++y)
    for (int x = 0; x < size.width; ++x) {
      const float r2 = (x - mouth.x) * (x - mouth.x) + (y - mouth.y) * (y - mouth.y);
      g(y, x) = cv::Vec2f(-0.1f * (x - mouth.x), 0) * std::exp(-r2 / (2 * 25.f * 25.f));
    }
  cv::Mat1f p_avg;
  cv::remap(p_lit, p_avg, map_from_displacement(g), cv::noArray(), cv::INTER_CUBIC,
            cv::BORDER_REPLICATE);
  auto to_bgr = [](const cv::Mat1f& m) {
    cv::Mat1b b;
    m.convertTo(b, CV_8U);
    cv::Mat3b c;
    cv::cvtColor(b, c, cv::COLOR_GRAY2BGR);
    return c;
  };
  driver.average_dense = to_bgr(d_avg);
  puppet.average_dense = to_bgr(p_avg);
  // The puppet's model has its fiducials where its average shows them.
  for (cv::Point2f& p : puppet.mean_fiducials) p = shown_at(p, g);

  const GridCorrespondence c =
      grid_correspondence(driver, puppet, CorrespondenceParams::from_config(S.T.config));
  cv::Mat1b inner;
  cv::erode(S.T.shape.mask, inner, cv::Mat(), cv::Point(-1, -1), 10);
  double err = 0, back = 0;
  int n = 0;
  for (int y = 0; y < size.height; ++y)
    for (int x = 0; x < size.width; ++x) {
      if (!inner(y, x)) continue;
      // The driver's point x shows in the puppet at x' with x' + g(x') = x.
      const cv::Vec2f xp = c.driver_to_puppet(y, x);
      const cv::Vec2f gx = g(cv::Point(cvRound(xp[0]), cvRound(xp[1])));
      err += cv::norm(xp + gx - cv::Vec2f(float(x), float(y)));
      // And back again.
      const cv::Vec2f xd = c.puppet_to_driver(y, x);
      back += cv::norm(xd - (cv::Vec2f(float(x), float(y)) + g(y, x)));
      ++n;
    }
  INFO("forward error " << err / n << " px, backward " << back / n << " px");
  CHECK(err / n < 0.5);
  CHECK(back / n < 0.5);
  // A match of two faces folds nowhere: its Jacobian's determinant (1 for the identity; the
  // puppet's mouth is 10 % wider) stays near 1 over the face.
  for (const cv::Mat2f* map : {&c.driver_to_puppet, &c.puppet_to_driver}) {
    double lo = 1e9, hi = -1e9;
    for (int y = 1; y + 1 < size.height; ++y)
      for (int x = 1; x + 1 < size.width; ++x) {
        if (!inner(y, x)) continue;
        const double det = test::jacobian_determinant(*map, x, y);
        lo = std::min(lo, det), hi = std::max(hi, det);
      }
    INFO("Jacobian determinant " << lo << " to " << hi);
    CHECK(lo > 0.7);
    CHECK(hi < 1.3);
  }
}

TEST_CASE("driver flow: the flow halved and doubled as cv::resize and a scaling make it",
          "[driver_flow]") {
  std::mt19937 rng(4);
  std::uniform_real_distribution<float> value(-3.f, 3.f);
  for (const cv::Size size : {cv::Size(194, 244), cv::Size(8, 6)}) {
    cv::Mat2f flow(size);
    for (auto& f : flow) f = cv::Vec2f(value(rng), value(rng));
    cv::Mat2f half, expected;
    halve_flow(flow, half);
    cv::resize(flow, expected, {size.width / 2, size.height / 2}, 0, 0, cv::INTER_AREA);
    expected *= 0.5;
    REQUIRE(half.size() == expected.size());
    CHECK(cv::norm(half, expected, cv::NORM_INF) < 1e-6);

    cv::Mat2f doubled;
    double_flow(half, doubled);
    cv::resize(half, expected, size, 0, 0, cv::INTER_LINEAR);
    expected *= 2;
    REQUIRE(doubled.size() == size);
    CHECK(cv::norm(doubled, expected, cv::NORM_INF) < 1e-5);
  }
}
