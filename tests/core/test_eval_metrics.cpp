// The building blocks of persona eval: statistics, requirements, the recogniser, plots.
#include <catch2/catch.hpp>

#include <cmath>
#include <random>

#include <opencv2/imgproc.hpp>

#include "eval/baseline.hpp"
#include "eval/evaluation.hpp"
#include "eval/identity.hpp"
#include "eval/metrics.hpp"
#include "eval/plot.hpp"
#include "eval/requirements.hpp"
#include "math/least_squares.hpp"
#include "synthetic_face.hpp"

using namespace persona;
using Catch::Matchers::Contains;

TEST_CASE("eval metrics: correlation, quantiles, motion", "[eval]") {
  const std::vector<double> a{1, 2, 3, 4, 5}, b{2, 4, 6, 8, 10}, c{5, 4, 3, 2, 1};
  CHECK(eval::correlate(a, b, 1e-6).r == Approx(1));
  CHECK(eval::correlate(a, c, 1e-6).r == Approx(-1));
  const auto still = eval::correlate(a, {3, 3, 3, 3, 3}, 1e-6);
  CHECK(still.r == 0);
  CHECK(still.output_still);
  CHECK_FALSE(still.driver_still);
  // A frozen output still jitters: 5 % of the driver's spread is frozen, 50 % is not.
  const std::vector<double> jitter{3, 3.1, 3, 3.1, 3}, half{1, 1.5, 2, 2.5, 3};
  CHECK(eval::correlate(a, jitter, 1e-6, 0.15).output_still);
  CHECK(eval::correlate(a, jitter, 1e-6, 0.15).r == 0);
  CHECK(eval::correlate(a, half, 1e-6, 0.15).r == Approx(1));
  // The gain is the amplitude: the slope of the output on the driver.
  CHECK(eval::correlate(a, half, 1e-6, 0.15).gain == Approx(0.5));
  CHECK(eval::correlate(a, b, 1e-6).gain == Approx(2));
  CHECK(eval::correlate(a, jitter, 1e-6, 0.15).gain == Approx(0).margin(0.02));  // frozen
  CHECK(std::isnan(eval::correlate({3, 3, 3, 3, 3}, a, 1e-6).gain));             // a still driver
  CHECK(eval::quantile({4, 1, 3, 2}, 0.5) == Approx(2.5));
  CHECK(eval::quantile({1, 2, 3, 4, 5}, 0.95) == Approx(4.8));
  CHECK(std::isnan(eval::quantile({}, 0.5)));

  cv::Mat1b x(20, 20, uchar(10)), y(20, 20, uchar(10)), mask(20, 20, uchar(0));
  y(cv::Rect(0, 0, 10, 20)) = 30;
  mask(cv::Rect(5, 0, 10, 20)) = 255;
  CHECK(eval::mean_abs_change(x, y, mask) == Approx(10));  // half the mask changed by 20
  CHECK(std::isnan(eval::mean_abs_change(x, y, cv::Mat1b(20, 20, uchar(0)))));
}

TEST_CASE("eval metrics: the correlation a perfect output can reach through the landmarks' noise",
          "[eval]") {
  // A mouth opening slowly (0.5 Hz at 30 fps) by amplitude A, measured on driver and output
  // alike with white noise sigma: a perfect output correlates at A^2 / (A^2 + sigma^2) on
  // average, its gain attenuated by the same factor, and the ceiling says so from the
  // driver's series alone.
  std::mt19937 rng(11);
  for (const double snr : {0.5, 1.0, 3.0}) {
    const double sigma = 0.004, amplitude = snr * sigma;  // the sine's standard deviation
    std::normal_distribution<double> noise(0, sigma);
    std::vector<double> driver, output;
    for (int i = 0; i < 3000; ++i) {
      const double open = 0.05 + amplitude * std::sqrt(2.0) * std::sin(2 * M_PI * 0.5 * i / 30);
      driver.push_back(open + noise(rng));
      output.push_back(open + noise(rng));
    }
    const double expected = snr * snr / (snr * snr + 1);
    const auto c = eval::correlate(driver, output, 1e-6);
    INFO("signal/noise " << snr << ": r " << c.r << ", gain " << c.gain << ", ceiling " << c.ceiling
                         << ", expected " << expected);
    CHECK(c.r == Approx(expected).margin(0.04));
    CHECK(c.gain == Approx(expected).margin(0.04));
    CHECK(c.ceiling == Approx(expected).margin(0.04));
    CHECK(eval::series_noise(driver) == Approx(sigma).epsilon(0.08));
  }
  CHECK(eval::series_noise({1.0}) == 0);
}

TEST_CASE("eval metrics: the same motion of a face twice as contrasted is as stable per contrast",
          "[eval]") {
  // A textured face region moving 1 px a frame, in two videos alike but for the texture's
  // contrast (x2): twice the gray change, twice the gradient, and per contrast the same.
  cv::Mat1f base(120, 160);
  cv::randu(base, -1, 1);
  cv::GaussianBlur(base, base, cv::Size(0, 0), 2.0);
  const cv::Mat1b region = [] {
    cv::Mat1b m(120, 100, uchar(0));
    m(cv::Rect(30, 30, 40, 60)).setTo(255);
    return m;
  }();
  const cv::Mat1b none;
  const auto motion = [&](double contrast) {
    eval::StabilityStream stream(cv::Mat1b(10, 10, uchar(255)), 2.0);
    double m = 0, c = 0;
    int n = 0;
    for (int t = 0; t < 10; ++t) {
      cv::Mat1b frame;
      cv::Mat1f(base(cv::Rect(t, 0, 100, 120)) * 40 * contrast + 128).convertTo(frame, CV_8U);
      const auto step = stream.push(frame, region, {}, none);
      if (t > 0) m += step.motion, c += step.contrast, ++n;
    }
    return std::pair{m / n, c / n};
  };
  const auto [m1, c1] = motion(1);
  const auto [m2, c2] = motion(2);
  INFO("motion " << m1 << " and " << m2 << " gray levels, contrast " << c1 << " and " << c2);
  CHECK(m2 / m1 == Approx(2).epsilon(0.05));
  CHECK(c2 / c1 == Approx(2).epsilon(0.05));
  CHECK((m2 / c2) / (m1 / c1) == Approx(1).epsilon(0.05));
  // The gradient of a ramp rising 3 gray levels a pixel is 3.
  cv::Mat1b ramp(20, 40);
  for (int y = 0; y < 20; ++y)
    for (int x = 0; x < 40; ++x) ramp(y, x) = static_cast<uchar>(3 * x + 10);
  cv::Mat1b inside(20, 40, uchar(0));
  inside(cv::Rect(5, 5, 30, 10)).setTo(255);
  CHECK(eval::mean_gradient(ramp, inside) == Approx(3).epsilon(1e-6));
  CHECK(std::isnan(eval::mean_gradient(ramp, cv::Mat1b(20, 40, uchar(0)))));
  CHECK(eval::rms(cv::Mat1f(4, 4, 2.f), cv::Mat1b(4, 4, uchar(255))) == Approx(2));
}

TEST_CASE("eval metrics: flicker sees alternating detail, not a steady drift", "[eval]") {
  const cv::Mat3b base = test::grid_texture({120, 100});
  const cv::Mat1b mask(base.size(), uchar(255));
  const cv::Mat1f d = eval::detail(base, 2.0);
  CHECK(eval::flicker(d, d, d, mask) == 0);
  // A linear fade of the detail is smooth in time: no flicker.
  CHECK(eval::flicker(d * 0.8, d * 0.9, d * 1.0, mask) == Approx(0).margin(1e-4));
  // Detail that comes and goes frame to frame is flicker.
  CHECK(eval::flicker(d, d * 0.0, d, mask) > 1);
}

TEST_CASE("eval requirements: parsing, checking, messages", "[eval]") {
  const nlohmann::json r = {{"frames", 10},
                            {"identity", {{"puppet_share", 0.25}}},
                            {"self_reenactment", {{"psnr", "inf"}, {"ssim", nullptr}}}};
  const auto req = eval::parse_requirement("identity.puppet_share>=0.9");
  CHECK(req.key == "identity.puppet_share");
  CHECK(req.at_least);
  CHECK(req.value == 0.9);
  CHECK_FALSE(eval::parse_requirement("frames<=12").at_least);
  const auto failed = eval::failed_requirements(
      r, {req, eval::parse_requirement("frames<=12"), eval::parse_requirement("frames>=11"),
          eval::parse_requirement("self_reenactment.psnr>=inf"),
          eval::parse_requirement("self_reenactment.ssim>=0.5")});
  REQUIRE(failed.size() == 3);
  CHECK(failed[0] == "identity.puppet_share>=0.9 failed: measured 0.25");
  CHECK(failed[1] == "frames>=11 failed: measured 10");
  CHECK(failed[2] == "self_reenactment.ssim>=0.5 failed: not measured");
  CHECK_THROWS_WITH(eval::parse_requirement("frames>0"), Contains("expected KEY>=VALUE"));
  CHECK_THROWS_WITH(eval::parse_requirement("frames>=ten"), Contains("'ten' is not a number"));
  CHECK_THROWS_WITH(eval::report_value(r, "identity.share"),
                    Contains("no figure 'identity.share'"));
  CHECK_THROWS_WITH(eval::report_value(r, "identity"), Contains("not a figure"));
}

TEST_CASE("eval identity: the recogniser tells two synthetic faces apart", "[eval]") {
  test::TemplateFixture T;
  const eval::IdentityParams p = eval::IdentityParams::from_config(T.config);
  const cv::Mat3b a = test::grid_texture(T.grid.size());
  cv::Mat3b b;
  cv::flip(a, b, 0);  // same statistics, different face
  cv::RNG rng(7);
  const auto variant = [&](const cv::Mat3b& t) {
    cv::Mat3b n(t.size());
    rng.fill(n, cv::RNG::NORMAL, 0, 6);
    return eval::identity_image(t + n, T.shape.mask, T.shape.mask, p);
  };
  std::vector<cv::Mat1b> pa, pb;
  for (int i = 0; i < 5; ++i) pa.push_back(variant(a)), pb.push_back(variant(b));
  const eval::IdentityRecogniser rec(pa, pb, p);
  for (int i = 0; i < 5; ++i) {
    CHECK(rec.score(variant(a)).nearer_puppet());
    CHECK(rec.score(variant(a)).margin() > 0);
    CHECK_FALSE(rec.score(variant(b)).nearer_puppet());
  }
  CHECK_THROWS_AS(eval::IdentityRecogniser(pa, {}, p), std::invalid_argument);
}

TEST_CASE("eval plots: ticks, and charts that draw what they are given", "[eval]") {
  const auto unit = eval::nice_ticks(0, 1);
  REQUIRE(unit.size() == 6);
  for (int i = 0; i < 6; ++i) CHECK(unit[i] == Approx(0.2 * i));
  const auto t = eval::nice_ticks(-7.3, 18.2);
  CHECK(t.front() <= -7.3);
  CHECK(t.back() >= 18.2);

  eval::LineChart c;
  c.title = "t";
  c.series = {{"a", {0, 1, 2, 3}, {0, 1, NAN, 3}, eval::palette::kBlue, false}};
  const cv::Mat3b img = eval::draw_line_chart(c);
  CHECK(img.size() == c.size);
  // The series' colour is on the chart (the line and its legend entry).
  cv::Mat1b blue;
  cv::inRange(img, cv::Scalar(170, 100, 20), cv::Scalar(190, 120, 40), blue);
  CHECK(cv::countNonZero(blue) > 50);

  eval::BarChart b;
  b.categories = {"decode", "encode"};
  b.bar_labels = {"p50", "p99"};
  b.bar_colours = {eval::palette::kBlue, eval::palette::kOrange};
  b.values = {{1, 2}, {5, 8}};
  CHECK(eval::draw_bar_chart(b).size() == b.size);
}

TEST_CASE("eval baseline 1: the average texture follows the target's fiducials", "[eval]") {
  test::TemplateFixture T;
  const cv::Mat3b avg = test::grid_texture(T.grid.size());
  const auto& mean = T.frontal.landmarks;
  cv::Mat1b inner;
  cv::erode(T.shape.mask, inner, cv::Mat(), cv::Point(-1, -1), 8);
  // At the mean fiducials the warp is the identity.
  CHECK(eval::psnr(eval::fidelity(eval::baseline_texture(avg, mean, mean, 10), avg, inner).mse) >
        60);
  // Fiducials moved 3 px right and 2 px down: the texture moves with them.
  auto moved = mean;
  for (auto& p : moved) p += cv::Point2f(3, 2);
  cv::Mat3b shifted;
  cv::warpAffine(avg, shifted, cv::Matx23d(1, 0, 3, 0, 1, 2), avg.size(), cv::INTER_LINEAR,
                 cv::BORDER_REPLICATE);
  CHECK(eval::psnr(
            eval::fidelity(eval::baseline_texture(avg, mean, moved, 10), shifted, inner).mse) > 40);
}

TEST_CASE("least-squares slope: exact on a line, none for a still x", "[eval]") {
  const std::vector<double> x = {0, 1, 2, 3, 4}, y = {1, 1.5, 2, 2.5, 3};
  CHECK(least_squares_slope(x, y) == Approx(0.5).epsilon(1e-12));
  CHECK(std::isnan(least_squares_slope({1, 1, 1}, {0, 1, 2})));
  CHECK(std::isnan(least_squares_slope(x, y, 2)));  // x's standard deviation is 1.41
  CHECK(std::isnan(least_squares_slope({1}, {2})));
}
