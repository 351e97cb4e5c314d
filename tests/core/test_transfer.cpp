#include <catch2/catch.hpp>

#include <cmath>

#include <opencv2/imgproc.hpp>

#include "flow/driver_flow.hpp"
#include "synthetic_face.hpp"
#include "transfer/deformation_transfer.hpp"
#include "transfer/moved_landmarks.hpp"
#include "transfer/roughness.hpp"

using namespace persona;

namespace {

CanonicalGrid flat_grid(int w, int h) {
  CanonicalGrid g;
  g.width = w, g.height = h, g.px_per_cm = 10, g.origin_u = w / 2.0, g.origin_v = h / 2.0;
  return g;
}

// The blink's pair: a flat driver, the puppet 1.5x taller about the eye's centre (row 30 ->
// row 50). B is F's inverse, or wobbles about it by up to `wobble` grid px, as two flows
// estimated apart do, so that F(B(x')) != x'.
GridCorrespondence stretch(float wobble) {
  GridCorrespondence c;
  c.driver_to_puppet.create(60, 60);
  for (int v = 0; v < 60; ++v)
    for (int u = 0; u < 60; ++u) c.driver_to_puppet(v, u) = {float(u), 50 + 1.5f * (v - 30)};
  c.puppet_to_driver.create(100, 60);
  for (int v = 0; v < 100; ++v)
    for (int u = 0; u < 60; ++u)
      c.puppet_to_driver(v, u) = {u + wobble * std::sin(0.7f * v + 0.3f * u),
                                  30 + (v - 50) / 1.5f + wobble * std::cos(0.5f * u - 0.9f * v)};
  return c;
}

// The puppet vertices of the blink pair's upper lid: driver rows 24-26, away from the lid's
// ends (columns 20-40).
std::vector<cv::Point> upper_lid(const GridCorrespondence& c) {
  std::vector<cv::Point> lid;
  for (int v = 0; v < c.puppet_to_driver.rows; ++v)
    for (int u = 20; u <= 40; ++u) {
      const float dv = c.puppet_to_driver(v, u)[1];
      if (dv >= 24 && dv <= 26) lid.emplace_back(u, v);
    }
  return lid;
}

}  // namespace

TEST_CASE("transfer: the paper's blink closes a 1.5x taller eye by 1.5x the motion", "[transfer]") {
  // Driver: a flat face, eye between the upper lid (row 25) and the lower lid (row 35),
  // 1 cm tall; its upper lid (rows 23-27, columns 15-45) moves down onto the lower lid.
  const CanonicalGrid dg = flat_grid(60, 60), pg = flat_grid(60, 100);
  const GridSurface driver = grid_surface(cv::Mat1f::zeros(60, 60), cv::Mat1b(60, 60, 255), dg);
  const GridSurface puppet = grid_surface(cv::Mat1f::zeros(100, 60), cv::Mat1b(100, 60, 255), pg);
  const float eye_cm = 1.0f;
  cv::Mat3f delta = cv::Mat3f::zeros(60, 60);
  const cv::Rect lid(15, 23, 31, 5);
  delta(lid).setTo(cv::Vec3f(0, -eye_cm, 0));  // +y is up: the lid moves down

  // Puppet: the same face 1.5x taller about the eye centre (row 30 -> row 50).
  const GridCorrespondence c = stretch(0);

  TransferParams params;
  params.px_per_cm = pg.px_per_cm;
  params.rof.iterations = 300;
  DeformationTransfer transfer(driver, puppet, c, params);
  const cv::Mat3f out = transfer.process(delta);

  // The puppet's upper lid (driver rows 24-26, away from the lid's ends) travels 1.5 cm: its
  // own eye height, onto its own lower lid.
  const auto lid_vertices = upper_lid(c);
  CHECK(lid_vertices.size() > 60);
  for (const cv::Point& p : lid_vertices) {
    INFO("puppet vertex " << p);
    CHECK(transfer.raw_magnitude()(p) == Approx(1.5 * eye_cm).epsilon(1e-3));
    CHECK(out(p)[1] == Approx(-1.5 * eye_cm).epsilon(0.05));
    CHECK(std::abs(out(p)[0]) < 1e-4);
    CHECK(std::abs(out(p)[2]) < 1e-4);
  }
  // Where the driver does not move, neither does the puppet.
  CHECK(cv::norm(out.row(10)) < 1e-3);
}

TEST_CASE("transfer: a driver whose eye is sloped closes a flat puppet's eye all the way",
          "[transfer]") {
  // The blink's pair again, but the driver's face slopes: depth rises 0.5 cm per cm down the
  // face (27 degrees), and its lid's motion is its 1 cm down the face lifted onto that slope,
  // as driver_flow lifts its flow. The paper's 3-D direction and projection would take
  // cos^2 27 = 0.8 of it; along the face the puppet's lid still travels its own 1.5 cm.
  const CanonicalGrid dg = flat_grid(60, 60), pg = flat_grid(60, 100);
  cv::Mat1f slope(60, 60);
  for (int v = 0; v < 60; ++v) slope.row(v).setTo(0.5f * (v - 30) / dg.px_per_cm);
  const GridSurface driver = grid_surface(slope, cv::Mat1b(60, 60, 255), dg);
  const GridSurface puppet = grid_surface(cv::Mat1f::zeros(100, 60), cv::Mat1b(100, 60, 255), pg);
  cv::Mat3f delta = cv::Mat3f::zeros(60, 60);
  delta(cv::Rect(15, 23, 31, 5)).setTo(cv::Vec3f(0, -1, 0.5f));
  TransferParams params;
  params.px_per_cm = pg.px_per_cm;
  params.rof.iterations = 300;
  DeformationTransfer transfer(driver, puppet, stretch(0), params);
  const cv::Mat3f out = transfer.process(delta);
  const auto lid_vertices = upper_lid(stretch(0));
  CHECK(lid_vertices.size() > 60);
  for (const cv::Point& p : lid_vertices) {
    INFO("puppet vertex " << p);
    CHECK(transfer.raw_magnitude()(p) == Approx(1.5).epsilon(1e-3));
    CHECK(out(p)[1] == Approx(-1.5).epsilon(0.05));
    // On the puppet's own (flat) surface, not the driver's slope.
    CHECK(std::abs(out(p)[2]) < 1e-4);
  }
}

TEST_CASE("transfer: F(B(x')) != x': no motion moves nothing, a motion keeps its magnitude",
          "[transfer]") {
  const CanonicalGrid dg = flat_grid(60, 60), pg = flat_grid(60, 100);
  const GridSurface driver = grid_surface(cv::Mat1f::zeros(60, 60), cv::Mat1b(60, 60, 255), dg);
  const GridSurface puppet = grid_surface(cv::Mat1f::zeros(100, 60), cv::Mat1b(100, 60, 255), pg);
  const GridCorrespondence c = stretch(0.4f);
  TransferParams params;
  params.px_per_cm = pg.px_per_cm;
  params.rof.iterations = 0;           // the raw magnitudes f are judged
  const cv::Rect inner(8, 8, 44, 84);  // puppet pixels whose B stays inside the driver grid

  SECTION("a driver all but still (the whole face 1e-4 cm down): the puppet moves 1.5e-4 cm") {
    DeformationTransfer transfer(driver, puppet, c, params);
    transfer.process(cv::Mat3f(60, 60, cv::Vec3f(0, -1e-4f, 0)));
    cv::Mat1f err = cv::abs(transfer.raw_magnitude()(inner) - 1.5e-4f) * pg.px_per_cm;
    double worst;
    cv::minMaxLoc(err, nullptr, &worst);
    INFO("worst |f - 1.5e-4 cm|: " << worst << " grid px");
    CHECK(worst < 0.01);
  }
  SECTION("the blink: the puppet's upper lid travels its own eye height, 1.5 cm") {
    cv::Mat3f delta = cv::Mat3f::zeros(60, 60);
    delta(cv::Rect(15, 23, 31, 5)).setTo(cv::Vec3f(0, -1, 0));
    DeformationTransfer transfer(driver, puppet, c, params);
    transfer.process(delta);
    const auto lid = upper_lid(c);
    CHECK(lid.size() > 50);
    for (const cv::Point& p : lid) {
      INFO("puppet vertex " << p);
      CHECK(transfer.raw_magnitude()(p) == Approx(1.5).margin(0.01 / pg.px_per_cm));
    }
  }
}

TEST_CASE("transfer: driver = puppet gives back the driver's deformation", "[transfer]") {
  test::TemplateFixture T;
  const GridSurface face = grid_surface(T.shape.depth, T.shape.mask, T.grid);
  const cv::Size size = T.grid.size();
  // The driver's deformation as driver_flow makes it, a grid flow lifted onto the mean
  // surface: the mouth region moves down and out, by up to 3.2 grid px (0.27 cm).
  cv::Mat2f w(size);
  const cv::Point2f mouth = T.frontal.landmarks[62];
  for (int v = 0; v < size.height; ++v)
    for (int u = 0; u < size.width; ++u) {
      const float r2 = (u - mouth.x) * (u - mouth.x) + (v - mouth.y) * (v - mouth.y);
      w(v, u) = std::exp(-r2 / (2 * 18.f * 18.f)) * cv::Vec2f(0.8f, 3.1f);
    }
  const cv::Mat3f delta = lift_flow(w, T.shape.depth, T.grid);
  TransferParams params = TransferParams::from_config(T.config, T.grid);
  CHECK(params.rof.weight == 1.0);
  CHECK(params.rof.epsilon == 0.05);
  cv::Mat1b inner;
  cv::erode(T.shape.mask, inner, cv::Mat(), cv::Point(-1, -1), 4);

  // Before denoising the magnitudes are exactly the flow's length (cm); without denoising the
  // puppet's deformation is the driver's itself, depth and all.
  cv::Mat1f len(size);
  for (int v = 0; v < size.height; ++v)
    for (int u = 0; u < size.width; ++u)
      len(v, u) = static_cast<float>(cv::norm(w(v, u)) / T.grid.px_per_cm);
  TransferParams raw_params = params;
  raw_params.rof.weight = 0;
  DeformationTransfer raw(face, face, GridCorrespondence::identity(size), raw_params);
  const cv::Mat3f same = raw.process(delta).clone();
  cv::Mat1f raw_err;
  cv::absdiff(raw.raw_magnitude(), len, raw_err);
  double worst, worst_d = 0;
  cv::minMaxLoc(raw_err, nullptr, &worst, nullptr, nullptr, inner);
  CHECK(worst < 1e-4);  // cm, of up to 0.27: float and Gauss-Newton precision (1e-6 here)
  for (int v = 0; v < size.height; ++v)
    for (int u = 0; u < size.width; ++u)
      if (inner(v, u)) worst_d = std::max(worst_d, cv::norm(same(v, u) - delta(v, u)));
  CHECK(worst_d < 1e-4);

  // Denoised, it is the flow with its length denoised in the same way, lifted the same way:
  // the transfer itself adds nothing.
  DeformationTransfer transfer(face, face, GridCorrespondence::identity(size), params);
  const cv::Mat3f out = transfer.process(delta);
  RofState s;
  const cv::Mat1f denoised =
      rof_huber(cv::Mat1f(len * T.grid.px_per_cm), T.shape.mask, params.rof, s);
  cv::Mat2f w_denoised(size, cv::Vec2f(0, 0));
  for (int v = 0; v < size.height; ++v)
    for (int u = 0; u < size.width; ++u)
      if (cv::norm(w(v, u)) > 1e-6) w_denoised(v, u) = w(v, u) / cv::norm(w(v, u)) * denoised(v, u);
  const cv::Mat3f expect = lift_flow(w_denoised, T.shape.depth, T.grid);
  double max_err = 0;
  for (int v = 0; v < size.height; ++v)
    for (int u = 0; u < size.width; ++u)
      if (inner(v, u)) max_err = std::max(max_err, cv::norm(out(v, u) - expect(v, u)));
  CHECK(max_err < 1e-4);
}

TEST_CASE("transfer: a point off a smooth surface is located at its foot point", "[transfer]") {
  // A sphere of radius 8 cm on a 100 x 100 grid at 10 px/cm.
  const CanonicalGrid g = flat_grid(100, 100);
  cv::Mat1f depth(100, 100);
  for (int v = 0; v < 100; ++v)
    for (int u = 0; u < 100; ++u) {
      const cv::Point3f p = g.point(float(u), float(v), 0);
      depth(v, u) = std::sqrt(64.f - p.x * p.x - p.y * p.y);
    }
  const GridSurface sphere = grid_surface(depth, cv::Mat1b(100, 100, 255), g);
  for (const cv::Point p : {cv::Point(50, 50), cv::Point(30, 60), cv::Point(65, 35)}) {
    const cv::Vec3f n = surface_normal(sphere, cv::Point2f(p));
    const cv::Vec3f q = sphere.points(p) + 0.3f * n;
    const SurfacePoint foot = locate_on_surface(sphere, q, cv::Point2f(p) + cv::Point2f(-2, 3));
    INFO("at " << p << ": foot " << foot.position << ", offset " << foot.offset);
    CHECK(foot.position.x == Approx(p.x).margin(0.05));
    CHECK(foot.position.y == Approx(p.y).margin(0.05));
    CHECK(foot.offset.dot(n) == Approx(0.3).margin(2e-3));
  }
}

TEST_CASE("transfer: the AVX2 loop gives the generic loop's magnitudes", "[transfer]") {
  if (!DeformationTransfer::simd_available()) {
    WARN("no AVX2 + FMA here: only the generic loop runs, nothing to compare");
    return;
  }
  // Driver: the template; puppet: the template 1.3x deeper (its normals differ, so the
  // offsets turn). The mouth region moves by up to 1 cm (12 grid px) between frames, so
  // Gauss-Newton takes several steps, some at the 3 px limit; beyond 40 px nothing moves.
  test::TemplateFixture T;
  const GridSurface driver = grid_surface(T.shape.depth, T.shape.mask, T.grid);
  const GridSurface puppet = grid_surface(T.shape.depth * 1.3f, T.shape.mask, T.grid);
  const cv::Size size = T.grid.size();
  const TransferParams params = TransferParams::from_config(T.config, T.grid);
  DeformationTransfer vector(driver, puppet, GridCorrespondence::identity(size), params);
  DeformationTransfer generic(driver, puppet, GridCorrespondence::identity(size), params);
  generic.use_simd(false);
  const cv::Point2f mouth = T.frontal.landmarks[62];
  for (const float amplitude : {0.05f, 1.0f, 0.3f, 0.0f, 0.8f}) {
    cv::Mat3f delta(size, cv::Vec3f(0, 0, 0));
    for (int v = 0; v < size.height; ++v)
      for (int u = 0; u < size.width; ++u) {
        const float r2 = (u - mouth.x) * (u - mouth.x) + (v - mouth.y) * (v - mouth.y);
        if (r2 < 40 * 40)
          delta(v, u) = amplitude * std::exp(-r2 / (2 * 15.f * 15.f)) *
                        (cv::Vec3f(0.3f, -1.f, 0) + 0.2f * driver.normals(v, u));
      }
    vector.process(delta);
    generic.process(delta);
    cv::Mat1f diff;
    cv::absdiff(vector.raw_magnitude(), generic.raw_magnitude(), diff);
    double worst, largest;
    cv::minMaxLoc(diff, nullptr, &worst, nullptr, nullptr, T.shape.mask);
    cv::minMaxLoc(cv::abs(generic.raw_magnitude()), nullptr, &largest, nullptr, nullptr,
                  T.shape.mask);
    INFO("amplitude " << amplitude << " cm: largest |f| " << largest << " cm, worst difference "
                      << worst << " cm");
    CHECK(largest >= 0.5 * amplitude);
    CHECK(worst < 1e-4);
  }
}

TEST_CASE("roughness: the Laplacian energy of known fields", "[transfer]") {
  cv::Mat1b mask(40, 50, uchar(255));
  mask(cv::Rect(0, 0, 10, 40)) = 0;  // pixels next to it are left out: their stencil leaves it
  cv::Mat3f linear(40, 50), quadratic(40, 50), ridge(40, 50, cv::Vec3f(0, 0, 0));
  for (int y = 0; y < 40; ++y)
    for (int x = 0; x < 50; ++x) {
      linear(y, x) = {0.3f * x - 0.2f * y, 0.1f * y, 2.f};
      quadratic(y, x) = {0.05f * x * x, 0, 0.05f * y * y};  // Laplacian (0.1, 0, 0.1)
    }
  for (int x = 20; x < 50; x += 6) ridge.col(x).setTo(cv::Vec3f(0, 0, 1));  // folds 1 cm high
  CHECK(laplacian_energy(linear, mask) == Approx(0).margin(1e-9));
  CHECK(laplacian_energy(quadratic, mask) == Approx(0.02).epsilon(1e-4));
  // A fold's Laplacian is -2 on it and 1 on each side: per row, 5 folds (x = 20 ... 44) give
  // 5 x 4 + 10 x 1 over the 38 columns measured (x = 11 ... 48).
  CHECK(laplacian_energy(ridge, mask) == Approx(30.0 / 38).epsilon(1e-6));
  CHECK(std::isnan(laplacian_energy(linear, cv::Mat1b::zeros(40, 50))));
}

TEST_CASE("roughness: sliding along a carved surface changes no shape, another's slope does",
          "[transfer]") {
  // A surface carved with ridges 10 px apart (depth 0.05 sin(2 pi x / 10) cm on a 10 px/cm
  // grid: slopes up to 17 degrees) and its mesh slid 1 px to the right along it: each point's
  // depth follows the carving, the shape stays the same.
  const CanonicalGrid g = flat_grid(60, 40);
  cv::Mat1f depth(40, 60);
  for (int y = 0; y < 40; ++y)
    for (int x = 0; x < 60; ++x) depth(y, x) = 0.05f * std::sin(2 * float(CV_PI) * x / 10);
  const cv::Mat1b mask(40, 60, uchar(255));
  const cv::Mat3f slide = lift_flow(cv::Mat2f(40, 60, cv::Vec2f(1, 0)), depth, g);
  // The same motion taking on a slope of its own, 0.5 cm per cm on alternate rows (a crease
  // every other row).
  cv::Mat3f creased = slide.clone();
  for (int y = 0; y < 40; y += 2)
    for (int x = 0; x < 60; ++x) creased(y, x)[2] += 0.05f;
  cv::Mat3f scratch;
  const double slid = shape_roughness(slide, depth, g, mask, scratch);
  INFO("energy of the slide " << laplacian_energy(slide, mask) << ", as a shape " << slid);
  CHECK(laplacian_energy(slide, mask) > 5e-5);  // every carving in its depth
  CHECK(slid < 1e-9);
  CHECK(laplacian_energy(slide, mask, 2) == Approx(slid).margin(1e-9));  // no height to count
  // The crease's height off the surface is 0.05 cm on every other row: |Laplacian| 0.1.
  CHECK(shape_roughness(creased, depth, g, mask, scratch) == Approx(0.01).epsilon(1e-3));
}

TEST_CASE("moved landmarks: where the displacement takes the mean's", "[transfer]") {
  const CanonicalGrid g;
  // The rows below 150 move 0.5 cm down and 0.25 cm towards the image's right (model x).
  cv::Mat3f d(g.size(), cv::Vec3f(0, 0, 0));
  d.rowRange(150, g.height).setTo(cv::Vec3f(0.25f, -0.5f, 3));
  const std::vector<cv::Point2f> points = {{97, 120}, {97.4f, 150.2f}, {-5, 300}};
  const auto moved = moved_landmarks(points, d, g);
  CHECK(moved[0] == points[0]);
  const float dx = 0.25f * float(g.px_per_cm), dy = 0.5f * float(g.px_per_cm);
  CHECK(moved[1].x == Approx(97.4 + dx));
  CHECK(moved[1].y == Approx(150.2 + dy));
  // Outside the grid: its nearest pixel's displacement.
  CHECK(moved[2].x == Approx(-5 + dx));
  CHECK(moved[2].y == Approx(300 + dy));
}
