#include "eval/metrics.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <limits>
#include <numeric>

#include <opencv2/imgproc.hpp>

#include "face/landmarks.hpp"
#include "math/least_squares.hpp"

namespace persona::eval {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

double dist(const std::vector<cv::Point2f>& l, int a, int b) {
  return cv::norm(l[a] - l[b]);
}

double stddev(const std::vector<double>& v, double m) {
  double s = 0;
  for (double x : v) s += (x - m) * (x - m);
  return std::sqrt(s / v.size());
}

std::vector<cv::Point2f> mean_shape(const std::vector<std::vector<cv::Point2f>>& shapes) {
  std::vector<cv::Point2f> m(kLandmarks, {0, 0});
  for (const auto& s : shapes)
    for (int i = 0; i < kLandmarks; ++i) m[i] += s[i];
  for (auto& p : m) p *= 1.f / shapes.size();
  return m;
}

}  // namespace

ExpressionFeatures expression_features(const std::vector<cv::Point2f>& l) {
  assert(l.size() == kLandmarks);
  const double iod = inter_ocular(l);
  ExpressionFeatures f;
  f.mouth = inner_lip_gap(l) / iod;
  f.eyes = (dist(l, 37, 41) + dist(l, 38, 40) + dist(l, 43, 47) + dist(l, 44, 46)) / 4 / iod;
  return f;
}

Correlation correlate(const std::vector<double>& driver, const std::vector<double>& output,
                      double still_std, double still_ratio) {
  assert(driver.size() == output.size());
  Correlation c;
  if (driver.size() < 2) {
    c.driver_still = c.output_still = true;
    return c;
  }
  const double md = mean(driver), mo = mean(output);
  const double sd = stddev(driver, md), so = stddev(output, mo);
  c.driver_still = sd < still_std;
  c.output_still = so < still_std || so < still_ratio * sd;
  double cov = 0;
  for (size_t i = 0; i < driver.size(); ++i) cov += (driver[i] - md) * (output[i] - mo);
  cov /= static_cast<double>(driver.size());
  if (c.driver_still) return c;
  const double noise = series_noise(driver);
  c.ceiling = std::max(0.0, 1 - noise * noise / (sd * sd));
  c.gain = least_squares_slope(driver, output);  // a frozen output's: its (near-zero) slope
  if (c.output_still) return c;
  c.r = std::clamp(cov / (sd * so), -1.0, 1.0);
  return c;
}

double series_noise(const std::vector<double>& x) {
  if (x.size() < 2) return 0;
  std::vector<double> steps;
  for (size_t i = 1; i < x.size(); ++i) steps.push_back(std::abs(x[i] - x[i - 1]));
  auto mid = steps.begin() + steps.size() / 2;
  std::nth_element(steps.begin(), mid, steps.end());
  return *mid / (0.6745 * std::sqrt(2.0));
}

std::vector<double> expression_residuals(const std::vector<std::vector<cv::Point2f>>& driver,
                                         const std::vector<std::vector<cv::Point2f>>& output) {
  assert(driver.size() == output.size());
  std::vector<double> out;
  if (driver.empty()) return out;
  const auto md = mean_shape(driver), mo = mean_shape(output);
  const double iod = inter_ocular(md);
  for (size_t f = 0; f < driver.size(); ++f) {
    double s = 0;
    for (int i : kFiducialIndices) s += cv::norm((driver[f][i] - md[i]) - (output[f][i] - mo[i]));
    out.push_back(s / kFiducials / iod);
  }
  return out;
}

PoseErrors pose_errors(const std::vector<Pose>& driver, const std::vector<Pose>& output) {
  assert(driver.size() == output.size());
  PoseErrors e;
  for (size_t i = 0; i < driver.size(); ++i) {
    e.deg.push_back(rotation_difference_deg(driver[i], output[i]));
    const HeadAngles d = head_angles(driver[i]), o = head_angles(output[i]);
    e.mean_offset.yaw += (o.yaw - d.yaw) / driver.size();
    e.mean_offset.pitch += (o.pitch - d.pitch) / driver.size();
    e.mean_offset.roll += (o.roll - d.roll) / driver.size();
  }
  return e;
}

double quantile(std::vector<double> v, double q) {
  if (v.empty()) return kNaN;
  std::sort(v.begin(), v.end());
  const double pos = q * (v.size() - 1);
  const size_t lo = static_cast<size_t>(std::floor(pos));
  const size_t hi = std::min(lo + 1, v.size() - 1);
  return v[lo] + (pos - lo) * (v[hi] - v[lo]);
}

double mean(const std::vector<double>& v) {
  if (v.empty()) return kNaN;
  return std::accumulate(v.begin(), v.end(), 0.0) / v.size();
}

double mean_abs_change(const cv::Mat1b& a, const cv::Mat1b& b, const cv::Mat1b& mask) {
  if (cv::countNonZero(mask) == 0) return kNaN;
  cv::Mat1b d;
  cv::absdiff(a, b, d);
  return cv::mean(d, mask)[0];
}

double mean_gradient(const cv::Mat1b& gray, const cv::Mat1b& mask) {
  const cv::Rect box = cv::boundingRect(mask);
  if (box.empty() || cv::countNonZero(mask(box)) == 0) return kNaN;
  // The box and a pixel round it, so the Sobel taps at its edge read the frame.
  const cv::Rect grown = (box - cv::Point(1, 1) + cv::Size(2, 2)) & cv::Rect({}, gray.size());
  cv::Mat1f gx, gy, magnitude;
  cv::Sobel(gray(grown), gx, CV_32F, 1, 0, 3, 1.0 / 8);
  cv::Sobel(gray(grown), gy, CV_32F, 0, 1, 3, 1.0 / 8);
  cv::magnitude(gx, gy, magnitude);
  const cv::Rect inner = box - grown.tl();
  return cv::mean(magnitude(inner), mask(box))[0];
}

double rms(const cv::Mat1f& image, const cv::Mat1b& mask) {
  const int n = cv::countNonZero(mask);
  if (n == 0) return kNaN;
  return cv::norm(image, cv::NORM_L2, mask) / std::sqrt(double(n));
}

cv::Mat1f detail(const cv::Mat3b& texture, double sigma) {
  cv::Mat1b gray;
  cv::cvtColor(texture, gray, cv::COLOR_BGR2GRAY);
  cv::Mat1f g, blur;
  gray.convertTo(g, CV_32F);
  cv::GaussianBlur(g, blur, {0, 0}, sigma);
  return g - blur;
}

double flicker(const cv::Mat1f& d0, const cv::Mat1f& d1, const cv::Mat1f& d2,
               const cv::Mat1b& mask) {
  if (cv::countNonZero(mask) == 0) return kNaN;
  const cv::Mat1f hp = cv::abs(d1 - 0.5f * (d0 + d2));
  return cv::mean(hp, mask)[0];
}

Fidelity fidelity(const cv::Mat3b& a, const cv::Mat3b& b, const cv::Mat1b& mask) {
  assert(a.size() == b.size() && a.size() == mask.size());
  Fidelity f;
  const int n = cv::countNonZero(mask);
  if (n == 0) return {kNaN, kNaN};
  cv::Mat3f d;
  cv::subtract(a, b, d, cv::noArray(), CV_32F);
  const cv::Scalar sq = cv::mean(d.mul(d), mask);
  f.mse = (sq[0] + sq[1] + sq[2]) / 3;

  // SSIM map of the gray images; statistics from the Gaussian window over all pixels.
  cv::Mat1f x, y;
  cv::Mat1b ga, gb;
  cv::cvtColor(a, ga, cv::COLOR_BGR2GRAY);
  cv::cvtColor(b, gb, cv::COLOR_BGR2GRAY);
  ga.convertTo(x, CV_32F);
  gb.convertTo(y, CV_32F);
  const auto blur = [](const cv::Mat1f& m) {
    cv::Mat1f o;
    cv::GaussianBlur(m, o, {11, 11}, 1.5);
    return o;
  };
  const cv::Mat1f mx = blur(x), my = blur(y);
  const cv::Mat1f sxx = blur(x.mul(x)) - mx.mul(mx), syy = blur(y.mul(y)) - my.mul(my);
  const cv::Mat1f sxy = blur(x.mul(y)) - mx.mul(my);
  constexpr float c1 = 6.5025f, c2 = 58.5225f;  // (0.01 * 255)^2, (0.03 * 255)^2
  cv::Mat1f num = (2 * mx.mul(my) + c1).mul(2 * sxy + c2);
  cv::Mat1f den = (mx.mul(mx) + my.mul(my) + c1).mul(sxx + syy + c2);
  cv::Mat1f ssim;
  cv::divide(num, den, ssim);
  f.ssim = cv::mean(ssim, mask)[0];
  return f;
}

double psnr(double mse) {
  if (mse <= 0) return std::numeric_limits<double>::infinity();
  return 10 * std::log10(255.0 * 255.0 / mse);
}

}  // namespace persona::eval
