// Laplacian pyramids and the eq. 2-3 blends against exact expectations.
#include <chrono>
#include <cmath>
#include <random>

#include <catch2/catch.hpp>
#include <opencv2/imgproc.hpp>

#include "texture/pyramid.hpp"

using namespace persona;

namespace {

const cv::Size kGrid(194, 244);

// A face-like texture: smooth colour field plus fine detail, values ~0..1.
cv::Mat texture(unsigned seed, double detail = 0.15) {
  cv::theRNG().state = seed;
  cv::Mat smooth(kGrid, CV_32FC3), fine(kGrid, CV_32FC3);
  cv::randu(smooth, 0, 1);
  cv::GaussianBlur(smooth, smooth, {0, 0}, 12);
  cv::normalize(smooth, smooth, 0.3, 0.7, cv::NORM_MINMAX);
  cv::randu(fine, -detail, detail);
  return smooth + fine;
}

std::vector<cv::Point2f> fiducials_at(float offset, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> a(0, 2 * float(CV_PI));
  std::vector<cv::Point2f> f;
  for (int k = 0; k < 49; ++k) {
    const float t = a(rng);
    f.emplace_back(50 + k * 2 + offset * std::cos(t), 100 + k + offset * std::sin(t));
  }
  return f;
}

std::vector<cv::Point2f> target_fiducials() {
  return fiducials_at(0, 1);
}

double psnr(const cv::Mat& a, const cv::Mat& b, double peak) {
  const double mse = cv::norm(a, b, cv::NORM_L2SQR) / (a.total() * a.channels());
  return 10 * std::log10(peak * peak / mse);
}

}  // namespace

TEST_CASE("Laplacian pyramid collapses back exactly", "[pyramid]") {
  const cv::Mat x = texture(3) * 255;
  for (int levels : {1, 3, 5}) {
    const auto pyr = laplacian_pyramid(x, levels);
    REQUIRE(int(pyr.size()) == levels);
    CHECK(pyr.back().size() == x.size());  // finest band last, at full size
    CHECK(pyr[0].cols <= (x.cols + (1 << (levels - 1))) >> (levels - 1));  // coarsest first
    const double err = cv::norm(collapse_pyramid(pyr), x, cv::NORM_INF);
    INFO(levels << " levels: max collapse error " << err << " (values 0-255)");
    CHECK(err < 1e-4);
  }
  CHECK_THROWS_AS(laplacian_pyramid(x, 0), std::invalid_argument);
  CHECK_THROWS_AS(laplacian_pyramid(x, 12), std::invalid_argument);
  CHECK_THROWS_AS(laplacian_pyramid(cv::Mat(10, 10, CV_8UC3), 2), std::invalid_argument);
}

TEST_CASE("multi-scale blend of one photo reproduces it", "[pyramid]") {
  const cv::Mat x = texture(4);
  const auto f = target_fiducials();
  const cv::Mat out = blend_multiscale({x}, {f}, fiducials_at(3, 2), 5, {});
  const double db = psnr(out, x, 1.0);
  INFO("PSNR " << db << " dB");
  CHECK(db > 45);
}

TEST_CASE("eq. 3 weights: uniform at the coarsest level, expression-driven at the finest",
          "[pyramid]") {
  // Same texture (different noise) in every photo, so the Laplacian responses are alike
  // and the expression term decides; photo 3 has exactly the target's fiducials.
  std::vector<cv::Mat> photos;
  std::vector<std::vector<cv::Point2f>> fid;
  const float offsets[] = {3, 2, 1.5f, 0, 2.5f, 4};
  for (int i = 0; i < 6; ++i) {
    cv::Mat noise(kGrid, CV_32FC3);
    cv::theRNG().state = 100 + i;
    cv::randn(noise, 0, 0.01);
    photos.push_back(texture(5) + noise);
    fid.push_back(offsets[i] == 0 ? target_fiducials() : fiducials_at(offsets[i], 10 + i));
  }
  const ExpressionWeightParams params;
  const auto sim = expression_similarity(fid, target_fiducials(), params.sigma);
  CHECK(sim[3] == 1.0);
  const BlendBank bank = make_blend_bank(photos, 5);
  const auto w0 = level_weights(bank, 0, sim, params);
  for (const auto& w : w0) CHECK(cv::norm(w - 1.0 / 6, cv::NORM_INF) < 1e-7);
  const auto w4 = level_weights(bank, 4, sim, params);
  cv::Mat1f total(w4[0].size(), 0.f);
  for (const auto& w : w4) total += w;
  CHECK(cv::norm(total - 1.0, cv::NORM_INF) < 1e-5);  // normalised over the photos
  std::vector<double> mean(6);
  for (int i = 0; i < 6; ++i) mean[i] = cv::mean(w4[i])[0];
  const int best = int(std::max_element(mean.begin(), mean.end()) - mean.begin());
  INFO("mean finest-level weights: " << mean[0] << " " << mean[1] << " " << mean[2] << " "
                                     << mean[3] << " " << mean[4] << " " << mean[5]);
  CHECK(best == 3);
  // At most pixels, not just on average.
  int wins = 0;
  for (int y = 0; y < w4[3].rows; ++y)
    for (int x = 0; x < w4[3].cols; ++x) {
      bool top = true;
      for (int i = 0; i < 6; ++i) top = top && (i == 3 || w4[3](y, x) >= w4[i](y, x));
      wins += top;
    }
  CHECK(wins > 0.8 * w4[3].total());
}

TEST_CASE("multi-scale keeps the collection's colour where single-scale does not", "[pyramid]") {
  // Photos differ in global brightness, and the darkest ones have the target expression:
  // eq. 2 at a single scale follows them; eq. 3 averages the low frequencies uniformly.
  std::vector<cv::Mat> photos;
  std::vector<std::vector<cv::Point2f>> fid;
  const int n = 10;
  for (int i = 0; i < n; ++i) {
    const double brightness = 0.5 + 1.0 * i / (n - 1);  // 0.5 .. 1.5
    photos.push_back(texture(20 + i) * brightness);
    fid.push_back(fiducials_at(0.4f * i, 30 + i));  // photo 0 nearest the target
  }
  cv::Mat mean = cv::Mat::zeros(kGrid, CV_32FC3);
  for (const auto& p : photos) mean += p / double(n);
  const ExpressionWeightParams params;
  const auto t0 = std::chrono::steady_clock::now();
  const cv::Mat multi = blend_multiscale(photos, fid, target_fiducials(), 5, params);
  const double ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  const cv::Mat single = blend_single_scale(photos, fid, target_fiducials(), params);
  // Low-frequency colour: the images blurred far beyond the detail scale.
  const auto low = [](const cv::Mat& m) {
    cv::Mat b;
    cv::GaussianBlur(m, b, {0, 0}, 16, 16, cv::BORDER_REPLICATE);
    return b;
  };
  const cv::Mat lm = low(mean);
  const auto rel_dev = [&](const cv::Mat& x) {
    cv::Mat d;
    cv::absdiff(low(x), lm, d);
    return cv::norm(d, cv::NORM_INF) / cv::norm(lm, cv::NORM_INF);
  };
  const double dm = rel_dev(multi), ds = rel_dev(single);
  WARN("low-frequency deviation from the collection mean: multi-scale "
       << dm * 100 << " %, single-scale " << ds * 100 << " %; " << n << "-photo blend " << ms
       << " ms");
  CHECK(dm < 0.02);
  CHECK(ds > 0.1);
}

TEST_CASE("blend rejects bad input", "[pyramid]") {
  const cv::Mat x = texture(6);
  CHECK_THROWS_AS(blend_multiscale({}, {}, target_fiducials(), 5, {}), std::invalid_argument);
  CHECK_THROWS_AS(
      blend_multiscale({x, x(cv::Rect(0, 0, 100, 100)).clone()},
                       {target_fiducials(), target_fiducials()}, target_fiducials(), 5, {}),
      std::invalid_argument);
  CHECK_THROWS_AS(
      blend_multiscale({x}, {fiducials_at(0, 1), fiducials_at(0, 1)}, target_fiducials(), 5, {}),
      std::invalid_argument);
}
