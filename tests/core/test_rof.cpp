#include <catch2/catch.hpp>

#include <random>

#include <opencv2/imgproc.hpp>

#include "math/rof.hpp"

using namespace persona;

namespace {

double psnr(const cv::Mat1f& a, const cv::Mat1f& b, const cv::Mat1b& mask, double peak) {
  cv::Mat1f d = a - b;
  const double mse = cv::mean(d.mul(d), mask)[0];
  return 10 * std::log10(peak * peak / mse);
}

/// The fully converged solution, for reference: many more iterations than a frame gets.
cv::Mat1f converged(const cv::Mat1f& g, const cv::Mat1b& mask, RofParams p) {
  p.iterations = 3000;
  RofState s;
  return rof_huber(g, mask, p, s).clone();
}

}  // namespace

TEST_CASE("rof: the energy decreases monotonically to the converged minimum", "[rof]") {
  std::mt19937 rng(1);
  cv::Mat1f g(60, 50);
  cv::randn(g, 0, 0.3);
  cv::Mat1b mask(g.size(), 255);
  cv::circle(mask, {5, 5}, 8, 0, cv::FILLED);  // a hole: the domain need not be a rectangle
  // The iterates of one solve (k iterations from the same cold start, k = 1, 2, ...).
  RofParams p;
  double previous = rof_huber_energy(g, g, mask, p);
  for (int k = 1; k <= 120; ++k) {
    p.iterations = k;
    RofState s;
    rof_huber(g, mask, p, s);
    const double e = rof_huber_energy(s.f, g, mask, p);
    INFO("iteration " << k << ": " << e << " after " << previous);
    // The solver runs in float: at convergence, steps are below float rounding (1e-7).
    REQUIRE(e <= previous + 1e-6 * std::abs(previous));
    previous = e;
  }
  const double optimum = rof_huber_energy(converged(g, mask, RofParams{}), g, mask, p);
  CHECK(previous >= optimum - 1e-6 * optimum);
  CHECK(previous <= optimum * 1.0001);
}

TEST_CASE("rof: a noisy piecewise-constant image is restored with > 10 dB gain", "[rof]") {
  cv::Mat1f clean(120, 100, 0.f);
  cv::rectangle(clean, cv::Rect(20, 20, 40, 50), 1.f, cv::FILLED);
  cv::circle(clean, {70, 85}, 18, 0.6f, cv::FILLED);
  cv::Mat1f noise(clean.size());
  std::mt19937 rng(5);
  cv::randn(noise, 0, 0.25);
  const cv::Mat1f noisy = clean + noise;
  const cv::Mat1b mask(clean.size(), 255);
  // Contrast 1 with noise sigma 0.25 calls for a TV weight of the noise scale; the paper's
  // weight 1 applies to its f, whose noise is larger (see config/default.toml).
  RofParams p;
  p.weight = 0.25;
  p.iterations = 300;
  RofState s;
  const cv::Mat1f restored = rof_huber(noisy, mask, p, s);
  const double before = psnr(noisy, clean, mask, 1.0), after = psnr(restored, clean, mask, 1.0);
  INFO("PSNR " << before << " dB -> " << after << " dB");
  CHECK(after - before > 10.0);
}

TEST_CASE("rof: a 1-D step matches its known solution", "[rof]") {
  // One row, a step of height h between two runs of n samples. With the Huber corner far
  // below the jump, the ROF solution moves each run towards the other by weight / n
  // (the TV subgradient on one edge spread over the run), exactly, while h > 2 weight / n.
  const int n = 20;
  const float h = 2.f;
  cv::Mat1f g(1, 2 * n);
  for (int x = 0; x < 2 * n; ++x) g(0, x) = x < n ? 0.f : h;
  const cv::Mat1b mask(g.size(), 255);
  RofParams p;
  p.weight = 1.0;
  p.epsilon = 1e-4;
  p.iterations = 20000;
  RofState s;
  const cv::Mat1f f = rof_huber(g, mask, p, s);
  for (int x = 0; x < 2 * n; ++x) {
    const double expect = x < n ? p.weight / n : h - p.weight / n;
    INFO("x = " << x);
    CHECK(f(0, x) == Approx(expect).margin(2e-3));
  }
}

TEST_CASE("rof: a warm start from the previous frame reaches 1 % in the frame's iterations",
          "[rof]") {
  cv::Mat1f g0(244, 194);
  std::mt19937 rng(9);
  cv::randn(g0, 0, 0.2);
  cv::GaussianBlur(g0, g0, cv::Size(0, 0), 8);
  cv::Mat1f noise(g0.size());
  cv::randn(noise, 0, 0.05);
  g0 += noise;
  cv::Mat1b mask(g0.size(), 0);
  cv::ellipse(mask, {97, 122}, {90, 115}, 0, 0, 360, 255, cv::FILLED);
  const RofParams p;  // the paper's: weight 1, eps 0.05, the configured iterations
  RofState s;
  rof_huber(g0, mask, p, s);  // "previous frame"
  cv::Mat1f g1 = g0 * 1.05f;  // the next frame: a little more of the same expression
  rof_huber(g1, mask, p, s);
  const cv::Mat1f ref = converged(g1, mask, p);
  const double rel = cv::norm(s.f, ref, cv::NORM_L2, mask) / cv::norm(ref, cv::NORM_L2, mask);
  INFO("relative L2 distance to the converged solve " << rel);
  CHECK(rel < 0.01);
}
