// The measurements of `persona eval` as free functions over plain values (issue 6):
// expression features and their agreement, pose error, temporal stability and image
// fidelity. No video here: the command feeds them, the tests give them known answers.
#pragma once

#include <limits>
#include <vector>

#include <opencv2/core.hpp>

#include "geometry/pose.hpp"

namespace persona::eval {

/// Openings of a face, from its 68 landmarks on the canonical grid, in units of its
/// inter-ocular distance (outer eye corners) so faces of any size compare.
struct ExpressionFeatures {
  double mouth = 0;  ///< inner-lip opening: 62-66 (mid), 61-67, 63-65
  double eyes = 0;   ///< eyelid opening, both eyes: 37-41, 38-40, 43-47, 44-46
};
ExpressionFeatures expression_features(const std::vector<cv::Point2f>& grid_landmarks);

/// Pearson correlation of two series. A series whose standard deviation is below
/// `still_std` carries no signal to correlate, nor does an output that moves less than
/// `still_ratio` times the driver (a frozen output still jitters with the landmark fit):
/// r is 0 and the side is flagged. `gain` is the amplitude: the least-squares slope of the
/// output on the driver (1: the output opens as far as the driver; 0.5: half as far), NaN
/// where the driver is still. `ceiling` is the highest r a perfect output can reach when the
/// landmarks measure both series with the driver's noise: 1 - noise^2 / variance, the noise
/// the white part of the driver's series (series_noise); the least-squares gain of such an
/// output is attenuated by the same factor (regression dilution).
struct Correlation {
  double r = 0;
  double gain = std::numeric_limits<double>::quiet_NaN();
  double ceiling = std::numeric_limits<double>::quiet_NaN();
  bool driver_still = false;
  bool output_still = false;
};
Correlation correlate(const std::vector<double>& driver, const std::vector<double>& output,
                      double still_std, double still_ratio = 0);

/// The standard deviation of a series' white noise, from its frame-to-frame steps: the
/// median |x[i+1] - x[i]| over 0.6745 sqrt(2) (the median absolute deviation of the steps,
/// robust to the few large ones real motion makes). 0 for fewer than two samples.
double series_noise(const std::vector<double>& x);

/// Per-frame distance of expression residuals: each face's landmarks minus that face's mean
/// over the frames (so identity does not count), the mean over the 49 fiducials of the
/// distance between driver and output residuals, in inter-ocular distances of the driver.
std::vector<double> expression_residuals(const std::vector<std::vector<cv::Point2f>>& driver,
                                         const std::vector<std::vector<cv::Point2f>>& output);

/// Angle between driver and output head orientations per frame (degrees), and the mean
/// signed yaw/pitch/roll difference output - driver (a constant offset shows here).
struct PoseErrors {
  std::vector<double> deg;
  HeadAngles mean_offset;
};
PoseErrors pose_errors(const std::vector<Pose>& driver, const std::vector<Pose>& output);

/// The q-quantile (0..1, linear interpolation) of values; NaN when empty.
double quantile(std::vector<double> values, double q);
/// The mean; NaN when empty.
double mean(const std::vector<double>& values);

/// Mean absolute gray change between two frames inside `mask` (0-255 levels); NaN when
/// the mask is empty.
double mean_abs_change(const cv::Mat1b& a, const cv::Mat1b& b, const cv::Mat1b& mask);
/// Mean gradient magnitude of a frame inside `mask` (3x3 Sobel, gray levels per pixel): its
/// contrast, which a given motion turns into proportionate gray change. NaN when the mask is
/// empty.
double mean_gradient(const cv::Mat1b& gray, const cv::Mat1b& mask);
/// Root mean square of an image inside `mask`; NaN when the mask is empty.
double rms(const cv::Mat1f& image, const cv::Mat1b& mask);

/// Fine detail of a canonical face texture: gray minus its Gaussian blur (sigma px), so
/// flicker measures the details the texture synthesis adds, not lighting or motion.
cv::Mat1f detail(const cv::Mat3b& texture, double sigma);
/// Temporal high-pass of three consecutive detail images inside `mask`: the mean of
/// |d1 - (d0 + d2) / 2| (gray levels). Steady or smoothly changing detail gives ~0.
double flicker(const cv::Mat1f& d0, const cv::Mat1f& d1, const cv::Mat1f& d2,
               const cv::Mat1b& mask);

/// Fidelity of image a to image b inside a mask: mean squared error over the channels
/// (0-255 levels) and the mean SSIM of the gray images (Gaussian window, sigma 1.5,
/// Wang et al. 2004) over the mask pixels.
struct Fidelity {
  double mse = 0;
  double ssim = 1;
};
Fidelity fidelity(const cv::Mat3b& a, const cv::Mat3b& b, const cv::Mat1b& mask);

/// PSNR of 8-bit images from their mean squared error: +infinity for identical images.
double psnr(double mse);

}  // namespace persona::eval
