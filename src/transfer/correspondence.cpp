#include "transfer/correspondence.hpp"

#include <algorithm>
#include <stdexcept>

#include <opencv2/imgproc.hpp>

#include "face/landmarks.hpp"
#include "flow/driver_flow.hpp"
#include "geometry/warp.hpp"
#include "math/tps.hpp"

namespace persona {

CorrespondenceParams CorrespondenceParams::from_config(const Config& cfg) {
  CorrespondenceParams p;
  p.tps_lambda = cfg.real("correspondence.tps_lambda", 0.0, 1e9);
  p.outline_step_px = cfg.real("correspondence.outline_step_px", 1.0, 1000.0);
  p.refine.alpha = static_cast<float>(cfg.real("correspondence.alpha", 0.0, 1000.0));
  p.refine.delta = static_cast<float>(cfg.real("correspondence.delta", 0.0, 1000.0));
  p.refine.gamma = static_cast<float>(cfg.real("correspondence.gamma", 0.0, 1000.0));
  p.refine.fixed_point_iterations =
      static_cast<int>(cfg.integer("correspondence.fixed_point_iterations", 1, 100));
  p.refine.sor_iterations = static_cast<int>(cfg.integer("correspondence.sor_iterations", 1, 100));
  return p;
}

namespace {

// Points every `step` px along the outline of a mask (its largest outer contour).
std::vector<cv::Point2f> outline(const cv::Mat1b& mask, double step) {
  std::vector<std::vector<cv::Point>> contours;
  cv::findContours(mask.clone(), contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
  std::vector<cv::Point2f> out;
  if (contours.empty()) return out;
  const auto& c =
      *std::max_element(contours.begin(), contours.end(),
                        [](const auto& a, const auto& b) { return a.size() < b.size(); });
  double along = step;  // arc length since the last point taken
  for (size_t i = 0; i < c.size(); ++i) {
    if (i > 0) along += cv::norm(c[i] - c[i - 1]);
    if (along >= step) out.emplace_back(c[i]), along = 0;
  }
  return out;
}

// from(x) ~ to(x + flow(x)): the spline taking `from`'s fiducials to `to`'s and the face's
// outline to itself, refined.
cv::Mat2f matched(const cv::Mat1b& from, const cv::Mat1b& to,
                  const std::vector<cv::Point2f>& from_fiducials,
                  const std::vector<cv::Point2f>& to_fiducials,
                  const std::vector<cv::Point2f>& edge, const CorrespondenceParams& p) {
  std::vector<cv::Point2f> src = fiducials49(from_fiducials), dst = fiducials49(to_fiducials);
  src.insert(src.end(), edge.begin(), edge.end());
  dst.insert(dst.end(), edge.begin(), edge.end());
  cv::Mat2f flow = displacement_from_map(ThinPlateSpline(src, dst, p.tps_lambda).map(from.size()));
  VariationalRefinement(p.refine).refine(from, to, flow);
  return flow;
}

}  // namespace

GridCorrespondence grid_correspondence(const PersonaModel& driver, const PersonaModel& puppet,
                                       const CorrespondenceParams& params) {
  if (driver.grid.size() != puppet.grid.size())
    throw std::runtime_error(
        "the driver and puppet models are on different canonical grids (" +
        std::to_string(driver.grid.width) + "x" + std::to_string(driver.grid.height) + " and " +
        std::to_string(puppet.grid.width) + "x" + std::to_string(puppet.grid.height) + ")");
  cv::Mat1b g8;
  cv::cvtColor(puppet.average_dense, g8, cv::COLOR_BGR2GRAY);
  cv::Mat1f puppet_avg;
  g8.convertTo(puppet_avg, CV_32F);
  const cv::Mat1f as_driver = relight(puppet_avg, puppet.mask & driver.mask, driver);

  cv::Mat1b a, b;
  as_driver.convertTo(a, CV_8U);
  puppet_avg.convertTo(b, CV_8U);
  // The grid's face outline is the template's on both: it stays where it is. Without it the
  // spline, fitted inside the face, carried 13 % of the Obama model's face (its border) off
  // the AOC model's, where the driver's surface and motion are not defined.
  const std::vector<cv::Point2f> edge = outline(puppet.mask & driver.mask, params.outline_step_px);
  GridCorrespondence c = GridCorrespondence::identity(driver.grid.size());
  // as_driver(x) ~ puppet(x + forward(x)): driver -> puppet, and back.
  c.driver_to_puppet += matched(a, b, driver.mean_fiducials, puppet.mean_fiducials, edge, params);
  c.puppet_to_driver += matched(b, a, puppet.mean_fiducials, driver.mean_fiducials, edge, params);
  return c;
}

}  // namespace persona
