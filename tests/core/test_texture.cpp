// The per-frame expression texture (src/texture/expression_texture) on synthetic
// collections with known answers: exact eq. 3 when every photo is summed, the eq. 3
// weight properties, a one-photo collection, the expression mode's warp, and the temporal
// smoothing of the weights.
#include <cmath>
#include <random>

#include <catch2/catch.hpp>
#include <opencv2/imgproc.hpp>

#include "face/landmarks.hpp"
#include "math/tps.hpp"
#include "texture/expression_texture.hpp"

using namespace persona;

namespace {

const cv::Size kGrid(96, 112);

// A textured photo: a smooth colour field plus detail, 0-255.
cv::Mat3b photo_texture(unsigned seed) {
  cv::theRNG().state = seed;
  cv::Mat3f smooth(kGrid), fine(kGrid);
  cv::randu(smooth, 0, 1);
  cv::GaussianBlur(smooth, smooth, {0, 0}, 8);
  cv::normalize(smooth, smooth, 60, 190, cv::NORM_MINMAX);
  cv::randu(fine, -30, 30);
  cv::GaussianBlur(fine, fine, {0, 0}, 0.7);
  cv::Mat3b out;
  cv::Mat(smooth + fine).convertTo(out, CV_8U);
  return out;
}

// 68 landmarks spread over the grid, moved by `expression` px in a random direction each.
std::vector<cv::Point2f> landmarks(float expression, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> angle(0, 2 * float(CV_PI));
  std::vector<cv::Point2f> f;
  for (int k = 0; k < 68; ++k) {
    const float t = angle(rng);
    f.emplace_back(20 + (k % 9) * 7 + expression * std::cos(t),
                   20 + (k / 9) * 9 + expression * std::sin(t));
  }
  return f;
}

// A photo of `frontal` with landmarks `fiducials`, aligned as the builder aligns it to
// the collection's mean landmarks (smooth TPS, no Collection Flow): texture(x) =
// frontal(T(x)), T the TPS from the mean fiducials to the photo's; all visible.
AlignedPhoto aligned_photo(const cv::Mat3b& frontal, const std::vector<cv::Point2f>& fiducials,
                           const std::vector<cv::Point2f>& mean,
                           double lambda = TextureParams{}.tps_lambda) {
  AlignedPhoto p;
  p.frontal = frontal;
  p.frontal_visible = cv::Mat1b(kGrid, 255);
  p.fiducials = fiducials;
  cv::Mat2f(kGrid, cv::Vec2f(0, 0)).convertTo(p.flow, CV_16FC2);
  const cv::Mat2f to_photo =
      ThinPlateSpline(fiducials49(mean), fiducials49(fiducials), lambda).map(kGrid);
  cv::remap(frontal, p.texture, to_photo, cv::noArray(), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
  p.visible = cv::Mat1b(kGrid, 255);
  return p;
}

// n photos, photo i with an expression offset growing with i.
PersonaModel collection(int n) {
  PersonaModel m;
  m.mean_fiducials = landmarks(0, 7);
  for (int i = 0; i < n; ++i)  // same directions, growing offsets
    m.photos.push_back(
        aligned_photo(photo_texture(100 + i), landmarks(1.5f * i, 7), m.mean_fiducials));
  return m;
}

TextureParams exact_params(int top_k) {
  TextureParams p;
  p.top_k = top_k;
  p.smoothing = 0;
  p.visibility_erode_px = 0;
  return p;
}

double psnr(const cv::Mat& a, const cv::Mat& b) {
  const double mse = cv::norm(a, b, cv::NORM_L2SQR) / (a.total() * a.channels());
  return 10 * std::log10(255.0 * 255.0 / mse);
}

}  // namespace

TEST_CASE("texture: with K = all photos the blend is exactly eq. 3", "[texture]") {
  const PersonaModel m = collection(12);
  ExpressionTexture tex(m, exact_params(12));
  const auto target = fiducials49(landmarks(4, 7));
  const cv::Mat3f ours = tex.synthesize(target).clone();

  std::vector<cv::Mat> photos;
  std::vector<std::vector<cv::Point2f>> f;
  for (const auto& p : m.photos) {
    cv::Mat3f x;
    p.texture.convertTo(x, CV_32F);
    photos.push_back(x);
    f.push_back(fiducials49(p.fiducials));
  }
  const cv::Mat reference = blend_multiscale(photos, f, target, 5, TextureParams{}.weights);
  CHECK(cv::norm(ours, reference, cv::NORM_INF) < 0.05);  // float rounding, 0-255 scale
  // The stored bands' 1/128 steps move each of the 4 band levels by 1/256 at most.
  const double error = cv::norm(ours, reference, cv::NORM_INF);
  INFO("largest difference from the float blend " << error << " gray levels");
  CHECK(error < 4 / 256.0 + 1e-3);
}

TEST_CASE("texture: black and white photos blend to no colour beyond black or white", "[texture]") {
  // Hard-edged photos out of phase: each level's band comes from other photos, and the
  // collapsed sum overshoots the edges (as a real collection's nostrils and lashes do).
  PersonaModel m;
  m.mean_fiducials = landmarks(0, 7);
  for (int i = 0; i < 6; ++i) {
    cv::Mat3b checker(kGrid);
    for (int y = 0; y < kGrid.height; ++y)
      for (int x = 0; x < kGrid.width; ++x)
        checker(y, x) = cv::Vec3b::all(((x + 2 * i) / 5 + (y + i) / 5) % 2 ? 255 : 0);
    m.photos.push_back(aligned_photo(checker, landmarks(1.5f * i, 7), m.mean_fiducials));
  }
  ExpressionTexture tex(m, exact_params(6));
  double lo = 0, hi = 0;
  cv::minMaxLoc(tex.synthesize(fiducials49(landmarks(4, 7))).reshape(1), &lo, &hi);
  CHECK(lo >= 0);
  CHECK(hi <= 255);
}

TEST_CASE("texture: the photo with the target expression has the largest fine-level weight",
          "[texture]") {
  const PersonaModel m = collection(10);
  ExpressionTexture tex(m, exact_params(10));
  tex.synthesize(fiducials49(m.photos[6].fiducials));
  REQUIRE(tex.contributors().front() == 6);
  const int finest = TextureParams{}.levels - 1;
  std::vector<double> mean(10);
  for (int i = 0; i < 10; ++i) mean[i] = cv::mean(tex.weight(i, finest))[0];
  for (int i = 0; i < 10; ++i)
    if (i != 6) CHECK(mean[6] > mean[i]);
  // Per pixel the weights are normalised over the photos.
  cv::Mat1f sum(tex.weight(0, finest).size(), 0.f);
  for (int i = 0; i < 10; ++i) sum += tex.weight(i, finest);
  CHECK(cv::norm(sum - 1, cv::NORM_INF) < 1e-4);
  // The coarsest level is the uniform term alone.
  double lo = 1e9, hi = 0;
  for (int i = 0; i < 10; ++i) {
    double a = 0, b = 0;
    cv::minMaxLoc(tex.weight(i, 0), &a, &b);
    lo = std::min(lo, a), hi = std::max(hi, b);
  }
  CHECK(hi / lo < 1.01);
}

TEST_CASE("texture: a one-photo collection reproduces the photo", "[texture]") {
  const PersonaModel m = collection(1);
  ExpressionTexture tex(m, exact_params(8));
  cv::Mat3f expected;
  m.photos[0].texture.convertTo(expected, CV_32F);
  CHECK(psnr(tex.synthesize(fiducials49(landmarks(3, 7))), expected) > 45);
}

TEST_CASE("texture: top-K stays near the blend of the whole collection", "[texture]") {
  const PersonaModel m = collection(40);
  ExpressionTexture all(m, exact_params(40)), top(m, exact_params(8));
  const auto target = fiducials49(landmarks(20, 7));
  const cv::Mat3f a = all.synthesize(target).clone(), t = top.synthesize(target).clone();
  cv::Mat diff;
  cv::absdiff(a, t, diff);
  CHECK(cv::mean(cv::mean(diff))[0] < 1.0);  // gray levels
  CHECK(psnr(a, t) > 40);
}

TEST_CASE("texture: with a face mask the blend is exact over the mask and its margin",
          "[texture]") {
  PersonaModel m = collection(12);
  TextureParams p = exact_params(8);
  p.region_margin_px = 3;
  const auto target = fiducials49(landmarks(5, 7));
  ExpressionTexture full(m, p);
  const cv::Mat3f everywhere = full.synthesize(target).clone();
  m.mask = cv::Mat1b(kGrid, 0);
  cv::ellipse(m.mask, {48, 56}, {25, 35}, 0, 0, 360, 255, cv::FILLED);
  ExpressionTexture masked(m, p);
  const cv::Mat3f ours = masked.synthesize(target);
  cv::Mat1b region;
  cv::dilate(m.mask, region, cv::getStructuringElement(cv::MORPH_RECT, {7, 7}));
  cv::Mat diff;
  cv::absdiff(ours, everywhere, diff);
  CHECK(cv::norm(diff, cv::NORM_INF, region) < 1e-3);
  // Beyond the margin the texture is the mean of the collection, not the blend.
  CHECK(cv::norm(diff, cv::NORM_INF, ~region) > 1);
}

TEST_CASE("texture: expression mode moves the photos to the target fiducials", "[texture]") {
  const PersonaModel m = collection(1);
  TextureParams p = exact_params(1);
  p.mode = TextureMode::expression;
  ExpressionTexture tex(m, p);
  // The target is the mean moved 3 px right: the TPS is that translation, the texture
  // moves with it, and its texture coordinates say so.
  auto target = fiducials49(m.mean_fiducials);
  for (auto& f : target) f.x += 3;
  const cv::Mat3f out = tex.synthesize(target);
  cv::Mat3f photo;
  m.photos[0].frontal.convertTo(photo, CV_32F);
  const cv::Rect inner(10, 10, kGrid.width - 20, kGrid.height - 20);
  const cv::Mat3f expected = photo(inner - cv::Point(3, 0));
  CHECK(psnr(out(inner), expected) > 45);
  const cv::Mat2f& uv = tex.texture_coordinates();
  REQUIRE(uv.size() == kGrid);
  cv::Mat2f moved(kGrid);
  for (int y = 0; y < kGrid.height; ++y)
    for (int x = 0; x < kGrid.width; ++x) moved(y, x) = cv::Vec2f(x + 3.f, float(y));
  CHECK(cv::norm(uv, moved, cv::NORM_INF) < 1e-3);
  // The neutral mode's texture stays on the mean grid.
  ExpressionTexture neutral(m, exact_params(1));
  neutral.synthesize(target);
  CHECK(neutral.texture_coordinates().empty());
}

TEST_CASE(
    "texture: expression mode warps each photo from its frontalized image, so detail the "
    "alignment to the mean squeezed is kept",
    "[texture]") {
  // The photo's landmarks are the mean's stretched to twice the height (what an opening
  // mouth does locally): aligned to the mean, its rows are squeezed into half as many grid
  // rows and lose their fine detail. At the photo's own expression the fig. 5 warp samples
  // the frontalized photo once, and an affine map is one the smooth TPS reproduces
  // exactly, so the result is the frontalized photo itself; moving the aligned photo
  // instead (a blend on the mean, then warped) cannot get the detail back.
  PersonaModel m;
  const std::vector<cv::Point2f> open = landmarks(0, 7);
  const float centre = kGrid.height / 2.f;
  m.mean_fiducials = open;
  for (auto& f : m.mean_fiducials) f.y = centre + (f.y - centre) / 2;
  // Fine horizontal creases, 3 rows apart: a squeeze by 2 aliases them away.
  cv::Mat3b creased = photo_texture(5);
  for (int y = 0; y < kGrid.height; y += 3) creased.row(y) -= cv::Scalar::all(50);
  m.photos.push_back(aligned_photo(creased, open, m.mean_fiducials));
  TextureParams p = exact_params(1);
  p.mode = TextureMode::expression;
  ExpressionTexture tex(m, p);
  const auto target = fiducials49(open);
  const cv::Mat3f ours = tex.synthesize(target);

  cv::Mat3f frontal, aligned, moved;
  m.photos[0].frontal.convertTo(frontal, CV_32F);
  m.photos[0].texture.convertTo(aligned, CV_32F);
  cv::remap(aligned, moved,
            ThinPlateSpline(target, fiducials49(m.mean_fiducials), p.tps_lambda).map(kGrid),
            cv::noArray(), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
  const cv::Rect middle(10, 30, kGrid.width - 20, kGrid.height - 60);  // squeezed, not cut
  const double warped_once = psnr(ours(middle), frontal(middle)),
               warped_twice = psnr(moved(middle), frontal(middle));
  INFO("PSNR against the frontalized photo: fig. 5 warp "
       << warped_once << " dB, aligned photo moved " << warped_twice << " dB");
  // Measured: 37.0 dB against 20.0 dB.
  CHECK(warped_once > 33);
  CHECK(warped_once > warped_twice + 10);
}

TEST_CASE("texture: expression mode refuses a model without frontalized photos", "[texture]") {
  PersonaModel m = collection(2);
  m.photos[1].frontal.release();  // as read from a format-1 file
  TextureParams p = exact_params(2);
  p.mode = TextureMode::expression;
  CHECK_THROWS_WITH(ExpressionTexture(m, p), Catch::Contains("frontalized photos"));
  CHECK_NOTHROW(ExpressionTexture(m, exact_params(2)));
}

TEST_CASE("texture: smoothing the weights damps a flickering target", "[texture]") {
  const PersonaModel m = collection(10);
  const auto a = fiducials49(m.photos[2].fiducials), b = fiducials49(m.photos[7].fiducials);
  const auto flicker = [&](double smoothing) {
    TextureParams p = exact_params(10);
    p.smoothing = smoothing;
    ExpressionTexture tex(m, p);
    cv::Mat3f prev = tex.synthesize(a).clone();
    double change = 0;
    for (int k = 1; k < 20; ++k) {
      const cv::Mat3f now = tex.synthesize(k % 2 ? b : a).clone();
      if (k > 10) change += cv::norm(now, prev, cv::NORM_L1) / now.total();
      prev = now;
    }
    return change;
  };
  const double raw = flicker(0), smooth = flicker(0.6);
  INFO("frame-to-frame change without / with smoothing: " << raw << " / " << smooth);
  CHECK(smooth < raw / 2);
  // After reset() the next frame is not pulled towards the last one.
  TextureParams p = exact_params(10);
  p.smoothing = 0.9;
  ExpressionTexture tex(m, p), fresh(m, exact_params(10));
  tex.synthesize(a);
  tex.reset();
  CHECK(cv::norm(tex.synthesize(b), fresh.synthesize(b), cv::NORM_INF) < 1e-3);
}

TEST_CASE("texture: a kept result is not overwritten by the next frame's", "[texture]") {
  const PersonaModel m = collection(10);
  for (const TextureMode mode : {TextureMode::neutral, TextureMode::expression}) {
    TextureParams p = exact_params(10);
    p.mode = mode;
    ExpressionTexture tex(m, p);
    const cv::Mat3f first = tex.synthesize(fiducials49(m.photos[2].fiducials));
    const cv::Mat3f copy = first.clone();
    const cv::Mat3f second = tex.synthesize(fiducials49(m.photos[7].fiducials));
    CHECK(cv::norm(first, copy, cv::NORM_INF) == 0);
    CHECK(cv::norm(first, second, cv::NORM_INF) > 1);
  }
}

TEST_CASE("texture: bad input is refused", "[texture]") {
  PersonaModel empty;
  empty.mean_fiducials = landmarks(0, 7);
  CHECK_THROWS_WITH(ExpressionTexture(empty, TextureParams{}),
                    Catch::Contains("the model holds no photos"));
  const PersonaModel m = collection(2);
  ExpressionTexture tex(m, TextureParams{});
  CHECK_THROWS_WITH(tex.synthesize(std::vector<cv::Point2f>(12)),
                    Catch::Contains("12 target fiducials, expected 49"));
}
