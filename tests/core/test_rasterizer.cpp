// The perspective rasterizer against references computed independently: exact pixel areas of
// a projected polygon, the inverse homography of a textured plane, triangles filled one by one
// with cv::fillPoly, and ray casting for visibility.
#include <cmath>
#include <random>

#include <catch2/catch.hpp>
#include <opencv2/core/utility.hpp>
#include <opencv2/imgproc.hpp>

#include "config/config.hpp"
#include "face/face_template.hpp"
#include "geometry/rasterize.hpp"
#include "render/rasterizer.hpp"
#include "render/vertex_normals.hpp"

using namespace persona;

namespace {

const cv::Size kSize(640, 480);
const Camera kCamera{700, {319.5, 239.5}};

// A w x h cm rectangle in the model plane z = `z`, split into n x n cells of two triangles,
// counter-clockwise from +z; texture coordinates map it onto the texture rectangle `uv`.
struct Mesh {
  std::vector<cv::Point3f> vertices;
  std::vector<cv::Point2f> uv;
  std::vector<cv::Vec3i> triangles;
};

void add_quad(Mesh& m, float w, float h, float z, cv::Rect2f uv, int n, cv::Point2f centre = {}) {
  const int base = static_cast<int>(m.vertices.size());
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i) {
      const float s = static_cast<float>(i) / n, r = static_cast<float>(j) / n;
      // Row j = 0 is the top (y up), matching texture row 0.
      m.vertices.emplace_back(centre.x + (s - 0.5f) * w, centre.y + (0.5f - r) * h, z);
      m.uv.emplace_back(uv.x + s * uv.width, uv.y + r * uv.height);
    }
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      const int a = base + j * (n + 1) + i, b = a + 1, c = a + n + 1, d = c + 1;
      // a b / c d with y up: (a, c, d) and (a, d, b) are counter-clockwise.
      m.triangles.emplace_back(a, c, d);
      m.triangles.emplace_back(a, d, b);
    }
}

cv::Mat3b checkerboard(int size, int square) {
  cv::Mat3b t(size, size);
  for (int y = 0; y < size; ++y)
    for (int x = 0; x < size; ++x)
      t(y, x) = ((x / square + y / square) % 2) ? cv::Vec3b(230, 200, 40) : cv::Vec3b(20, 60, 210);
  return t;
}

cv::Vec3d bilinear_ref(const cv::Mat3b& t, double u, double v) {
  u = std::clamp(u, 0.0, t.cols - 1.0), v = std::clamp(v, 0.0, t.rows - 1.0);
  const int x = std::min(static_cast<int>(u), t.cols - 2),
            y = std::min(static_cast<int>(v), t.rows - 2);
  const double fx = u - x, fy = v - y;
  cv::Vec3d out;
  for (int k = 0; k < 3; ++k)
    out[k] = (1 - fy) * ((1 - fx) * t(y, x)[k] + fx * t(y, x + 1)[k]) +
             fy * ((1 - fx) * t(y + 1, x)[k] + fx * t(y + 1, x + 1)[k]);
  return out;
}

// Area of a convex polygon inside each pixel square (Sutherland-Hodgman against its 4 sides).
cv::Mat1f exact_coverage(const std::vector<cv::Point2d>& polygon, cv::Size size) {
  cv::Mat1f cov(size, 0.f);
  const auto clip = [](const std::vector<cv::Point2d>& in, int axis, double bound, bool keep_less) {
    std::vector<cv::Point2d> out;
    for (size_t i = 0; i < in.size(); ++i) {
      const cv::Point2d p = in[i], q = in[(i + 1) % in.size()];
      const double pv = axis ? p.y : p.x, qv = axis ? q.y : q.x;
      const bool pin = keep_less ? pv <= bound : pv >= bound;
      const bool qin = keep_less ? qv <= bound : qv >= bound;
      if (pin) out.push_back(p);
      if (pin != qin) out.push_back(p + (q - p) * ((bound - pv) / (qv - pv)));
    }
    return out;
  };
  for (int y = 0; y < size.height; ++y)
    for (int x = 0; x < size.width; ++x) {
      std::vector<cv::Point2d> p = polygon;
      p = clip(p, 0, x - 0.5, false), p = clip(p, 0, x + 0.5, true);
      p = clip(p, 1, y - 0.5, false), p = clip(p, 1, y + 0.5, true);
      double a = 0;
      for (size_t i = 0; i < p.size(); ++i) a += p[i].cross(p[(i + 1) % p.size()]);
      cov(y, x) = static_cast<float>(std::abs(a) / 2);
    }
  return cov;
}

double iou(const cv::Mat1b& a, const cv::Mat1b& b) {
  return static_cast<double>(cv::countNonZero(a & b)) / cv::countNonZero(a | b);
}

// PSNR of a rendered BGR8 image against a double reference over a mask.
double psnr(const cv::Mat3b& img, const cv::Mat3d& ref, const cv::Mat1b& mask) {
  double se = 0;
  int n = 0;
  for (int y = 0; y < img.rows; ++y)
    for (int x = 0; x < img.cols; ++x)
      if (mask(y, x)) {
        const cv::Vec3d d = cv::Vec3d(img(y, x)) - ref(y, x);
        se += d.dot(d), n += 3;
      }
  REQUIRE(n > 0);
  return 10 * std::log10(255.0 * 255.0 / std::max(se / n, 1e-12));
}

// The image of a textured model plane z = 0 through the inverse homography: pixel -> model
// (x, y) -> texture, with texture coordinates affine in (x, y) as add_quad makes them.
cv::Mat3d plane_reference(const cv::Mat3b& tex, const Pose& pose, float w, float h, cv::Rect2f uv) {
  const cv::Matx33d Rt(pose.R(0, 0), pose.R(0, 1), pose.t[0], pose.R(1, 0), pose.R(1, 1), pose.t[1],
                       pose.R(2, 0), pose.R(2, 1), pose.t[2]);
  const cv::Matx33d Hinv = (kCamera.matrix() * Rt).inv();
  cv::Mat3d ref(kSize);
  for (int y = 0; y < kSize.height; ++y)
    for (int x = 0; x < kSize.width; ++x) {
      const cv::Vec3d m = Hinv * cv::Vec3d(x, y, 1);
      const double X = m[0] / m[2], Y = m[1] / m[2];
      ref(y, x) =
          bilinear_ref(tex, uv.x + (X / w + 0.5) * uv.width, uv.y + (0.5 - Y / h) * uv.height);
    }
  return ref;
}

std::vector<cv::Point2d> project_corners(const Pose& pose, float w, float h) {
  std::vector<cv::Point2d> p;
  for (auto c : {cv::Point2f(-w / 2, h / 2), cv::Point2f(w / 2, h / 2), cv::Point2f(w / 2, -h / 2),
                 cv::Point2f(-w / 2, -h / 2)})
    p.push_back(pose.project({c.x, c.y, 0}, kCamera));
  return p;
}

}  // namespace

TEST_CASE("textured quad: coverage is the exact area of its projected polygon", "[rasterizer]") {
  const float w = 16, h = 12;
  Mesh m;
  add_quad(m, w, h, 0, {0, 0, 255, 255}, 12);
  const Pose pose = pose_from_angles({25, -15, 10}, {1, -0.5, 40});
  Rasterizer r;
  r.render(m.vertices, m.triangles, m.uv, checkerboard(256, 16), pose, kCamera, kSize);
  const cv::Mat1f exact = exact_coverage(project_corners(pose, w, h), kSize);
  const cv::Mat1f& cov = r.coverage();

  CHECK(iou(cov >= 0.5f, exact >= 0.5f) > 0.99);
  // Where the pixel is fully inside or outside, so is the coverage: no cracks between the
  // 288 triangles, nothing outside.
  CHECK(cv::countNonZero((exact > 1 - 1e-6f) & (cov < 1.f)) == 0);
  CHECK(cv::countNonZero((exact <= 0.f) & (cov > 0.f)) == 0);
  // On edge pixels the 16 sub-samples estimate the area (quantisation alone: ~1/32); binary
  // coverage would be off by ~1/4 on average.
  const cv::Mat1b partial = ((exact > 0.f) & (exact < 1 - 1e-6f)) | ((cov > 0.f) & (cov < 1.f));
  const double mean_err = cv::mean(cv::abs(cov - exact), partial)[0];
  INFO("partial pixels " << cv::countNonZero(partial) << ", mean |coverage error| " << mean_err);
  CHECK(cv::countNonZero(partial) > 500);
  CHECK(mean_err < 0.04);
}

TEST_CASE("textured quad: checkerboard lookup matches the analytic image", "[rasterizer]") {
  const float w = 16, h = 12;
  const cv::Rect2f uv(0, 0, 255, 255);
  const cv::Mat3b tex = checkerboard(256, 16);
  Mesh m;
  add_quad(m, w, h, 0, uv, 12);
  const Pose pose = pose_from_angles({25, -15, 10}, {1, -0.5, 40});
  Rasterizer r;
  r.render(m.vertices, m.triangles, m.uv, tex, pose, kCamera, kSize);
  const cv::Mat3d ref = plane_reference(tex, pose, w, h, uv);
  const cv::Mat1b inside = r.coverage() >= 1.f;
  const double p = psnr(r.colour(), ref, inside);
  INFO("PSNR " << p << " dB");
  CHECK(p > 40);
  // The threshold has teeth: the same reference 3 pixels off scores far below it.
  cv::Mat3d shifted;
  cv::warpAffine(ref, shifted, cv::Matx23d(1, 0, 3, 0, 1, 0), kSize, cv::INTER_NEAREST);
  const double p_shifted = psnr(r.colour(), shifted, inside);
  INFO("3 pixels off: " << p_shifted << " dB");
  CHECK(p_shifted < 25);

  // The depth buffer holds 1 / camera z of the plane.
  const cv::Vec3d n = pose.R * cv::Vec3d(0, 0, 1);
  const double d = n.dot(pose.t);  // plane: n . X = d in camera coordinates
  const cv::Point c(400, 250);
  REQUIRE(inside(c));
  const cv::Vec3d ray = kCamera.matrix().inv() * cv::Vec3d(c.x, c.y, 1);
  CHECK(r.inverse_depth()(c) == Approx(n.dot(ray) / d).epsilon(1e-4));
}

TEST_CASE("textured quad: a padded 4-channel float texture draws the same colours",
          "[rasterizer]") {
  const cv::Rect2f uv(0, 0, 255, 255);
  cv::Mat3f tex3;
  checkerboard(256, 16).convertTo(tex3, CV_32F);
  cv::GaussianBlur(tex3, tex3, {0, 0}, 3);  // fractional texels, so rounding would show
  cv::Mat4f tex4;
  cv::cvtColor(tex3, tex4, cv::COLOR_BGR2BGRA);
  Mesh m;
  add_quad(m, 16, 12, 0, uv, 12);
  const Pose pose = pose_from_angles({25, -15, 10}, {1, -0.5, 40});
  Rasterizer three, four;
  three.render(m.vertices, m.triangles, m.uv, tex3, pose, kCamera, kSize);
  four.render(m.vertices, m.triangles, m.uv, tex4, pose, kCamera, kSize);
  REQUIRE(four.colour().type() == CV_32FC3);
  REQUIRE(cv::countNonZero(three.coverage()) > 10000);
  CHECK(cv::norm(three.colour(), four.colour(), cv::NORM_INF) == 0);
  CHECK(cv::norm(three.coverage(), four.coverage(), cv::NORM_INF) == 0);
}

TEST_CASE("perspective-correct interpolation on a strongly foreshortened plane", "[rasterizer]") {
  // Two triangles only, tilted 70 degrees: an affine (screen-linear) lookup is badly wrong.
  const float w = 20, h = 40;
  const cv::Rect2f uv(0, 0, 255, 255);
  const cv::Mat3b tex = checkerboard(256, 32);
  Mesh m;
  add_quad(m, w, h, 0, uv, 1);
  const Pose pose = pose_from_angles({10, 70, 0}, {0, 0, 30});
  Rasterizer r;
  r.render(m.vertices, m.triangles, m.uv, tex, pose, kCamera, kSize);
  const cv::Mat3d ref = plane_reference(tex, pose, w, h, uv);
  const cv::Mat1b inside = r.coverage() >= 1.f;
  REQUIRE(cv::countNonZero(inside) > 20000);
  const double p = psnr(r.colour(), ref, inside);

  // The affine lookup over the same two projected triangles.
  cv::Mat3d affine(kSize, cv::Vec3d(0, 0, 0));
  std::vector<cv::Point2f> s;
  for (const auto& v : m.vertices) s.push_back(pose.project(v, kCamera));
  for (const auto& t : m.triangles) {
    const cv::Point2f a = s[t[0]], b = s[t[1]], c = s[t[2]];
    const float area = (b - a).cross(c - a);
    for (int y = 0; y < kSize.height; ++y)
      for (int x = 0; x < kSize.width; ++x) {
        const cv::Point2f q(x, y);
        const float l0 = (c - b).cross(q - b) / area, l1 = (a - c).cross(q - c) / area;
        const float l2 = 1 - l0 - l1;
        if (l0 < 0 || l1 < 0 || l2 < 0) continue;
        const cv::Point2f u = l0 * m.uv[t[0]] + l1 * m.uv[t[1]] + l2 * m.uv[t[2]];
        affine(y, x) = bilinear_ref(tex, u.x, u.y);
      }
  }
  const double p_affine = psnr(r.colour(), affine, inside);
  INFO("PSNR perspective-correct " << p << " dB, against the affine lookup " << p_affine << " dB");
  CHECK(p > 40);
  CHECK(p_affine < 20);
}

TEST_CASE("overlapping quads: the nearer one wins whatever the drawing order", "[rasterizer]") {
  // Texture: left half one colour, right half another; the near quad samples the left half.
  cv::Mat3b tex(32, 64, cv::Vec3b(200, 30, 30));
  tex.colRange(32, 64).setTo(cv::Vec3b(30, 200, 30));
  Mesh near_first, far_first, near_quad, far_quad;
  add_quad(near_quad, 10, 10, 3, {2, 2, 26, 28}, 4, {-3, 0});
  add_quad(far_quad, 10, 10, 0, {36, 2, 26, 28}, 4, {3, 0});
  const auto join = [](const Mesh& a, const Mesh& b) {
    Mesh m = a;
    const int n = static_cast<int>(a.vertices.size());
    m.vertices.insert(m.vertices.end(), b.vertices.begin(), b.vertices.end());
    m.uv.insert(m.uv.end(), b.uv.begin(), b.uv.end());
    for (auto t : b.triangles) m.triangles.push_back(t + cv::Vec3i(n, n, n));
    return m;
  };
  const Pose frontal;  // t = (0, 0, 50): the near quad at camera z 47
  for (const Mesh& m : {join(near_quad, far_quad), join(far_quad, near_quad)}) {
    Rasterizer r;
    r.render(m.vertices, m.triangles, m.uv, tex, frontal, kCamera, kSize);
    const cv::Mat3b img = r.colour();
    // Model x in [-2, 2] is where both are; [-8, -2] only near, [2, 8] only far.
    const auto px = [&](float x) { return frontal.project({x, 0, 0}, kCamera); };
    const cv::Point overlap = px(0), near_only = px(-5), far_only = px(5);
    CHECK(img(overlap) == cv::Vec3b(200, 30, 30));
    CHECK(img(near_only) == cv::Vec3b(200, 30, 30));
    CHECK(img(far_only) == cv::Vec3b(30, 200, 30));
    CHECK(r.inverse_depth()(overlap) == Approx(1 / 47.0).epsilon(1e-5));
    CHECK(r.inverse_depth()(far_only) == Approx(1 / 50.0).epsilon(1e-5));
  }
}

TEST_CASE("sub-sample masks: the 32-bit lanes give the 64-bit masks", "[rasterizer]") {
  // Triangles from a pixel to past the 8192 px where the 64-bit path takes over, either
  // winding; pixels over their bounding box and beyond (edge values that decide alone).
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> unit(0, 1);
  int compared = 0, partial = 0, mismatched = 0;
  for (const float extent : {1.5f, 6.f, 40.f, 3000.f, 12000.f, 60000.f})
    for (int k = 0; k < 40; ++k) {
      const cv::Point2f o(unit(rng) * 100, unit(rng) * 100);
      const auto corner = [&] { return o + extent * cv::Point2f(unit(rng), unit(rng)); };
      const SnappedPoint a = snap(corner()), b = snap(corner()), c = snap(corner());
      ScreenTriangle tri;
      if (!tri.set(a, b, c)) continue;
      const SampleMasks masks(tri);
      for (int n = 0; n < 300; ++n) {
        // Mostly near a vertex, where edges cross pixels.
        const SnappedPoint v = n % 3 == 0 ? a : n % 3 == 1 ? b : c;
        const int spread = n < 200 ? 3 : static_cast<int>(extent) + 3;
        const int x = (v.x >> 8) + static_cast<int>((unit(rng) - 0.5f) * 2 * spread);
        const int y = (v.y >> 8) + static_cast<int>((unit(rng) - 0.5f) * 2 * spread);
        const std::uint16_t exact = tri.sample_mask(x, y);
        mismatched += masks(x, y) != exact;
        ++compared, partial += exact != 0 && exact != 0xffff;
      }
    }
  CHECK(mismatched == 0);
  CHECK(compared > 60000);
  CHECK(partial > 3000);
}

TEST_CASE("shared edges: a triangulated rectangle covers every pixel exactly once",
          "[rasterizer]") {
  // Vertices on a 10-pixel lattice (edges through pixel centres: every tie of the fill rule)
  // or jittered off it, random diagonals and random winding.
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> jitter(-2.4f, 2.4f);
  std::bernoulli_distribution coin;
  const cv::Rect rect(10, 20, 140, 100);
  for (const bool jittered : {false, true}) {
    const int nx = rect.width / 10, ny = rect.height / 10;
    std::vector<cv::Point2f> p;
    for (int j = 0; j <= ny; ++j)
      for (int i = 0; i <= nx; ++i) {
        cv::Point2f q(rect.x + 10.f * i, rect.y + 10.f * j);
        // Boundary vertices stay put so the outline is the rectangle.
        if (jittered && i > 0 && j > 0 && i < nx && j < ny)
          q += cv::Point2f(jitter(rng), jitter(rng));
        p.push_back(q);
      }
    cv::Mat1i count(200, 200, 0);
    ScreenTriangle tri;
    const auto draw = [&](int a, int b, int c) {
      // The jitter is small enough that no triangle folds over (it would cover twice).
      REQUIRE((p[b] - p[a]).cross(p[c] - p[a]) > 0);
      if (coin(rng)) std::swap(b, c);
      const SnappedPoint sa = snap(p[a]), sb = snap(p[b]), sc = snap(p[c]);
      if (!tri.set(sa, sb, sc)) return;
      tri.for_each_pixel(pixel_bounds(sa, sb, sc, cv::Rect(0, 0, 200, 200)),
                         [&](int x, int y, float, float, float) { ++count(y, x); });
    };
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i) {
        const int a = j * (nx + 1) + i, b = a + 1, c = a + nx + 1, d = c + 1;
        if (coin(rng))
          draw(a, b, d), draw(a, d, c);
        else
          draw(a, b, c), draw(b, d, c);
      }
    // Top-left rule on the outline: the top and left sides are in, bottom and right out.
    cv::Mat1i expected(200, 200, 0);
    expected(rect).setTo(1);
    INFO("jittered " << jittered);
    CHECK(cv::countNonZero(count != expected) == 0);
  }
}

TEST_CASE("template mesh: coverage is the union of its projected triangles", "[rasterizer]") {
  const FaceTemplate t = load_face_template(data_dir() / "template");
  const Pose pose = pose_from_angles({30, 10, -5}, {0.5, 1, 45});
  Rasterizer r;
  RasterOptions o;
  o.cull_back_faces = false;  // the silhouette of every triangle
  const std::vector<cv::Point2f> uv(t.vertices.size(), cv::Point2f(0, 0));
  const cv::Mat3b black(2, 2, cv::Vec3b(0, 0, 0));
  r.render(t.vertices, t.triangles, uv, black, pose, kCamera, kSize, o);
  // The reference fills each triangle at 4x resolution (fillConvexPoly is conservative by
  // about half a pixel at its own scale) and averages back down.
  constexpr int kScale = 4;
  cv::Mat1b fine(kSize * kScale, 0);
  for (const auto& tr : t.triangles) {
    std::vector<cv::Point> poly;
    for (int k = 0; k < 3; ++k) {
      const cv::Point2d q = pose.project(t.vertices[tr[k]], kCamera) * kScale +
                            cv::Point2d(1, 1) * (kScale - 1) / 2.0;
      poly.emplace_back(cvRound(q.x * 256), cvRound(q.y * 256));
    }
    cv::fillConvexPoly(fine, poly, 255, cv::LINE_8, 8);
  }
  cv::Mat1b coarse;
  cv::resize(fine, coarse, kSize, 0, 0, cv::INTER_AREA);
  cv::Mat1f ref;
  coarse.convertTo(ref, CV_32F, 1 / 255.0);
  const double v = iou(r.coverage() >= 0.5f, ref >= 0.5f);
  const double soft =
      cv::sum(cv::min(r.coverage(), ref))[0] / cv::sum(cv::max(r.coverage(), ref))[0];
  INFO("IoU " << v << ", soft IoU " << soft << " over " << cv::countNonZero(ref) << " pixels");
  CHECK(cv::countNonZero(ref) > 20000);
  CHECK(v > 0.99);
  CHECK(soft > 0.99);
  // The bands are independent: one thread (one band) gives the same bytes as several.
  const int threads = cv::getNumThreads();
  cv::setNumThreads(1);
  Rasterizer serial;
  serial.render(t.vertices, t.triangles, uv, black, pose, kCamera, kSize, o);
  cv::setNumThreads(threads);
  INFO("threads " << threads);
  CHECK(cv::norm(serial.coverage(), r.coverage(), cv::NORM_INF) == 0);
  CHECK(cv::norm(serial.inverse_depth(), r.inverse_depth(), cv::NORM_INF) == 0);
  // With back faces culled the front of a face seen from the front loses nothing.
  Rasterizer culled;
  culled.render(t.vertices, t.triangles, uv, black, Pose{}, kCamera, kSize);
  Rasterizer all;
  all.render(t.vertices, t.triangles, uv, black, Pose{}, kCamera, kSize, o);
  CHECK(iou(culled.coverage() > 0.f, all.coverage() > 0.f) > 0.99);
}

TEST_CASE("template turned 60 degrees hides the far cheek, as ray casting says", "[rasterizer]") {
  const FaceTemplate t = load_face_template(data_dir() / "template");
  const Pose pose = pose_from_angles({60, 0, 0}, {0, 0, 40});
  Rasterizer r;
  const std::vector<cv::Point2f> uv(t.vertices.size(), cv::Point2f(0, 0));
  const cv::Mat3b black(2, 2, cv::Vec3b(0, 0, 0));
  r.render(t.vertices, t.triangles, uv, black, pose, kCamera, kSize);

  std::vector<cv::Vec3d> cam;
  for (const auto& v : t.vertices) cam.push_back(pose.to_camera(v));
  // Moller-Trumbore from the camera centre: hidden if a triangle not touching the vertex is
  // crossed clearly before it.
  constexpr double kTol = 0.2;  // cm
  const auto hidden_by_rays = [&](int i) {
    const cv::Vec3d d = cam[i];
    const double len = std::sqrt(d.dot(d));
    for (const auto& tr : t.triangles) {
      if (tr[0] == i || tr[1] == i || tr[2] == i) continue;
      const cv::Vec3d e1 = cam[tr[1]] - cam[tr[0]], e2 = cam[tr[2]] - cam[tr[0]];
      const cv::Vec3d pv = d.cross(e2);
      const double det = e1.dot(pv);
      if (std::abs(det) < 1e-12) continue;
      const cv::Vec3d tv = -cam[tr[0]];
      const double u = tv.dot(pv) / det;
      const cv::Vec3d qv = tv.cross(e1);
      const double v = d.dot(qv) / det, s = e2.dot(qv) / det;
      if (u >= 0 && v >= 0 && u + v <= 1 && s > 0 && s * len < len - kTol) return true;
    }
    return false;
  };
  // The far side is the one moved away from the camera.
  int far = 0, far_hidden = 0, agree = 0, total = 0;
  for (int i = 0; i < static_cast<int>(t.vertices.size()); ++i) {
    const bool hidden = hidden_by_rays(i);
    const cv::Point p(cvRound(pose.project(t.vertices[i], kCamera).x),
                      cvRound(pose.project(t.vertices[i], kCamera).y));
    if (!cv::Rect(cv::Point(), kSize).contains(p)) continue;
    const float iz = r.inverse_depth()(p);
    const bool hidden_in_buffer = iz > 0 && 1 / iz < cam[i][2] - kTol;
    agree += hidden == hidden_in_buffer, ++total;
    if (std::abs(t.vertices[i].x) > 4 && cam[i][2] > pose.t[2]) ++far, far_hidden += hidden;
  }
  INFO("far-side vertices " << far << ", hidden " << far_hidden << "; agreement " << agree << "/"
                            << total);
  CHECK(far_hidden > 0.5 * far);
  CHECK(agree > 0.95 * total);
}

TEST_CASE("near plane and back-face culling", "[rasterizer]") {
  Mesh m;
  add_quad(m, 16, 12, 0, {0, 0, 1, 1}, 8);
  const cv::Mat3b tex(2, 2, cv::Vec3b(50, 100, 150));
  Rasterizer r;
  // Seen from behind: nothing when culled, everything otherwise.
  const Pose behind = pose_from_angles({180, 0, 0}, {0, 0, 40});
  r.render(m.vertices, m.triangles, m.uv, tex, behind, kCamera, kSize);
  CHECK(cv::countNonZero(r.coverage()) == 0);
  RasterOptions o;
  o.cull_back_faces = false;
  r.render(m.vertices, m.triangles, m.uv, tex, behind, kCamera, kSize, o);
  CHECK(cv::countNonZero(r.coverage()) > 10000);
  // Straddling the camera (tilted through z = 0): the part in front of the near plane is drawn,
  // nothing nearer than it; what the previous frame left is cleared.
  o.near = 2;
  const Pose through = pose_from_angles({0, 80, 0}, {0, 0, 3});
  r.render(m.vertices, m.triangles, m.uv, tex, through, kCamera, kSize, o);
  double max_iz;
  cv::minMaxLoc(r.inverse_depth(), nullptr, &max_iz);
  CHECK(max_iz <= 1 / 2.0);
  CHECK(cv::countNonZero(r.coverage()) > 0);
  Rasterizer fresh;
  fresh.render(m.vertices, m.triangles, m.uv, tex, through, kCamera, kSize, o);
  CHECK(cv::norm(r.coverage(), fresh.coverage(), cv::NORM_INF) == 0);
  CHECK(cv::norm(r.colour(), fresh.colour(), cv::NORM_INF) == 0);
  CHECK(cv::norm(r.inverse_depth(), fresh.inverse_depth(), cv::NORM_INF) == 0);
}

TEST_CASE("shaded mesh: ambient plus Lambert, normals per vertex", "[rasterizer]") {
  Mesh m;
  add_quad(m, 16, 12, 0, {0, 0, 1, 1}, 4);
  const std::vector<cv::Point3f> normals = vertex_normals(m.vertices, m.triangles);
  for (const auto& n : normals) REQUIRE(cv::norm(n - cv::Point3f(0, 0, 1)) < 1e-6);
  Light light;
  light.albedo = {100, 150, 200};
  light.ambient = 0.2f, light.diffuse = 0.6f;
  light.towards_light = {0, 0, -1};  // from the camera
  Rasterizer r;
  r.render_shaded(m.vertices, m.triangles, normals, light, Pose{}, kCamera, kSize);
  CHECK(cv::Mat3b(r.colour())(239, 319) == cv::Vec3b(80, 120, 160));
  light.towards_light = cv::normalize(cv::Vec3f(0, -1, -1));  // 45 degrees above
  r.render_shaded(m.vertices, m.triangles, normals, light, Pose{}, kCamera, kSize);
  const uchar b = cvRound(100 * (0.2 + 0.6 / std::sqrt(2.0)));
  CHECK(cv::Mat3b(r.colour())(239, 319)[0] == b);
  light.towards_light = {1, 0, 0};  // grazing: ambient only
  r.render_shaded(m.vertices, m.triangles, normals, light, Pose{}, kCamera, kSize);
  CHECK(cv::Mat3b(r.colour())(239, 319) == cv::Vec3b(20, 30, 40));
}

TEST_CASE("bad input is rejected", "[rasterizer]") {
  Mesh m;
  add_quad(m, 1, 1, 0, {0, 0, 1, 1}, 1);
  Rasterizer r;
  const cv::Mat3b tex(2, 2);
  CHECK_THROWS_AS(r.render(m.vertices, {{0, 1, 7}}, m.uv, tex, Pose{}, kCamera, kSize),
                  std::invalid_argument);
  CHECK_THROWS_AS(r.render(m.vertices, m.triangles, {}, tex, Pose{}, kCamera, kSize),
                  std::invalid_argument);
  CHECK_THROWS_AS(r.render(m.vertices, m.triangles, m.uv, cv::Mat1b(2, 2), Pose{}, kCamera, kSize),
                  std::invalid_argument);
}
