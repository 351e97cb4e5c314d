// The neutral mode's mouth interior (src/texture/mouth_interior) on a synthetic collection
// whose mouths are the same shape opened by different gaps, each photo's interior painted
// with where it is between the lips and which photo it is: the warp puts each photo's
// lips on the target's, and the photos chosen are those that open as far.
#include <catch2/catch.hpp>
#include <opencv2/imgproc.hpp>

#include "face/landmarks.hpp"
#include "texture/mouth_interior.hpp"

using namespace persona;

namespace {

constexpr float kCentreY = 170, kLeft = 70, kWidth = 54;

// The 68 landmarks of a face whose mouth (48-67) opens by `gap` grid px between the inner
// lips, every lip point at kCentreY + gap * (its offset): mouths of any gap are one vertical
// scaling of each other, so the smooth TPS between two of them is that affine map.
std::vector<cv::Point2f> face(float gap) {
  std::vector<cv::Point2f> f(kLandmarks, cv::Point2f(97, 120));
  f[36] = {60, 100};
  f[45] = {134, 100};  // inter-ocular distance 74
  f[33] = {97, 140};
  f[8] = {97, 215};
  const float outer_x[] = {0, 9, 18, 27, 36, 45, 54, 45, 36, 27, 18, 9};
  const float outer_u[] = {0, -1.1f, -1.2f, -1.25f, -1.2f, -1.1f, 0, 1.2f, 1.3f, 1.35f, 1.3f, 1.2f};
  for (int i = 0; i < 12; ++i) f[48 + i] = {kLeft + outer_x[i], kCentreY + gap * outer_u[i]};
  const float inner_x[] = {4, 15, 27, 39, 50, 39, 27, 15};
  const float inner_u[] = {0, -0.5f, -0.5f, -0.5f, 0, 0.5f, 0.5f, 0.5f};
  for (int i = 0; i < 8; ++i) f[60 + i] = {kLeft + inner_x[i], kCentreY + gap * inner_u[i]};
  return f;
}

std::vector<cv::Point2f> lips(const std::vector<cv::Point2f>& f) {
  return {f.begin() + 48, f.end()};
}

// A photo opened by `gap`, its frontal image: blue = `id`, green = the position along the
// mouth (0 at its left corner, 255 at its right), red = 128 + 100 x the position between
// the inner lips (-50 at the upper, +50 at the lower).
AlignedPhoto photo(float gap, int id, const CanonicalGrid& grid) {
  AlignedPhoto p;
  p.fiducials = face(gap);
  p.frontal.create(grid.size());
  for (int y = 0; y < grid.height; ++y)
    for (int x = 0; x < grid.width; ++x)
      p.frontal(y, x) = {cv::saturate_cast<uchar>(id),
                         cv::saturate_cast<uchar>(255 * (x - kLeft) / kWidth),
                         cv::saturate_cast<uchar>(128 + 100 * (y - kCentreY) / gap)};
  p.frontal_visible = cv::Mat1b(grid.size(), 255);
  return p;
}

// Gaps 4, 12 and 24 px (0.05, 0.16, 0.32 inter-ocular), blue 50, 150, 250.
PersonaModel collection() {
  PersonaModel m;
  m.mean_fiducials = face(2);
  m.photos = {photo(4, 50, m.grid), photo(12, 150, m.grid), photo(24, 250, m.grid)};
  return m;
}

// The patch's pixels inside the target's inner lips, shrunk by a pixel.
std::vector<cv::Point> inside(const MouthPatch& patch) {
  std::vector<cv::Point2f> inner(patch.lips.begin() + 12, patch.lips.end());
  std::vector<cv::Point> out;
  for (int y = 0; y < patch.canvas.height; ++y)
    for (int x = 0; x < patch.canvas.width; ++x) {
      const cv::Point2f g(float(patch.canvas.x + x), float(patch.canvas.y + y));
      if (cv::pointPolygonTest(inner, g, true) > 1) out.emplace_back(x, y);
    }
  return out;
}

// The mean blue of the patch inside the target's lips: which photos it shows.
double blue_inside(const MouthPatch& patch) {
  double sum = 0;
  const std::vector<cv::Point> pixels = inside(patch);
  for (const cv::Point& q : pixels) sum += patch.colour(q)[0];
  return sum / pixels.size();
}

}  // namespace

TEST_CASE("mouth interior: each photo's inner lips land on the target's",
          "[texture][mouth_interior]") {
  const PersonaModel m = collection();
  MouthInteriorParams p;
  p.photos = 3;
  MouthInterior interior(m, p);
  for (const float gap : {8.f, 12.f, 18.f, 30.f}) {
    const MouthPatch patch = interior.synthesize(lips(face(gap)));
    REQUIRE(patch.colour.size() == patch.canvas.size());
    const std::vector<cv::Point> pixels = inside(patch);
    REQUIRE(pixels.size() > 100);
    int along = 0, between = 0;
    for (const cv::Point& q : pixels) {
      const cv::Vec3f c = patch.colour(q);
      const float x = float(patch.canvas.x + q.x), y = float(patch.canvas.y + q.y);
      along += std::abs(c[1] - 255 * (x - kLeft) / kWidth) < 1.5f;
      between += std::abs(c[2] - (128 + 100 * (y - kCentreY) / gap)) < 1.5f;
    }
    INFO("gap " << gap << ": " << pixels.size() << " pixels");
    CHECK(along >= 0.99 * pixels.size());
    CHECK(between >= 0.99 * pixels.size());
  }
}

TEST_CASE("mouth interior: the photos chosen open as far as the target, not less",
          "[texture][mouth_interior]") {
  const PersonaModel m = collection();
  MouthInteriorParams p;
  p.photos = 3;
  p.smoothing = 0;
  MouthInterior interior(m, p);
  // Target gap -> the photo it must show: the nearest (12 px for 10), the wider of two as
  // near (24 px for 17, 12 px opened less: 5 px short counts 15), the widest for a gap
  // beyond every photo's.
  const std::pair<float, float> cases[] = {{12, 150}, {10, 150}, {17, 250}, {40, 250}};
  for (const auto& [gap, blue] : cases) {
    INFO("gap " << gap);
    CHECK(blue_inside(interior.synthesize(lips(face(gap)))) == Approx(blue).margin(2));
  }
}

TEST_CASE("mouth interior: its weights follow a change of gap over time",
          "[texture][mouth_interior]") {
  const PersonaModel m = collection();
  MouthInteriorParams p;
  p.smoothing = 0.6;
  MouthInterior interior(m, p);
  const auto blue = [&](float gap) { return blue_inside(interior.synthesize(lips(face(gap)))); };
  REQUIRE(blue(12) == Approx(150).margin(2));
  // The next frame opens to 24: the 12 px photo's weight decays by 0.6 a frame.
  const double next = blue(24);
  CHECK(next > 160);
  CHECK(next < 240);
  for (int i = 0; i < 10; ++i) blue(24);
  CHECK(blue(24) == Approx(250).margin(2));
  // A new shot starts from this frame's weights alone.
  interior.reset();
  CHECK(blue(12) == Approx(150).margin(2));
}

TEST_CASE("mouth interior: bad models and input are refused", "[texture][mouth_interior]") {
  PersonaModel m = collection();
  MouthInterior interior(m, {});
  const std::vector<cv::Point2f> three = {{1, 1}, {2, 2}, {3, 1}};
  CHECK_THROWS_AS(interior.synthesize(three), std::invalid_argument);
  for (AlignedPhoto& photo : m.photos) photo.frontal.release();
  CHECK_THROWS_AS(MouthInterior(m, {}), std::runtime_error);
  MouthInteriorParams bad;
  bad.sigma = 0;
  CHECK_THROWS_AS(MouthInterior(collection(), bad), std::invalid_argument);
}
