#include "flow/driver_flow.hpp"

#include <cassert>
#include <cmath>
#include <stdexcept>

#include <Eigen/Dense>
#include <opencv2/imgproc.hpp>

#include "face/landmarks.hpp"
#include "geometry/bilinear.hpp"
#include "geometry/warp.hpp"
#include "math/tps.hpp"

namespace persona {

DriverFlowParams DriverFlowParams::from_config(const Config& cfg) {
  DriverFlowParams p;
  p.alpha = cfg.real("driver_flow.alpha", 0.0, 1000.0);
  p.max_refinement_px = cfg.real("driver_flow.max_refinement_px", 0.0, 100.0);
  p.tps_lambda = cfg.real("tps.lambda", 0.0, 1e9);
  p.tps_step = static_cast<int>(cfg.integer("driver_flow.tps_step", 1, 64));
  p.dis_finest_scale = static_cast<int>(cfg.integer("driver_flow.dis_finest_scale", 0, 4));
  p.dis_patch_size = static_cast<int>(cfg.integer("driver_flow.dis_patch_size", 4, 32));
  p.dis_patch_stride = static_cast<int>(cfg.integer("driver_flow.dis_patch_stride", 1, 32));
  p.dis_descent_iterations =
      static_cast<int>(cfg.integer("driver_flow.dis_descent_iterations", 1, 100));
  p.dis_refinement_iterations =
      static_cast<int>(cfg.integer("driver_flow.dis_refinement_iterations", 0, 100));
  if (p.dis_patch_stride > p.dis_patch_size)
    throw std::runtime_error("config: driver_flow.dis_patch_stride must not exceed dis_patch_size");
  p.frontalize = FrontalizeParams::from_config(cfg);
  return p;
}

cv::Mat1f relight(const cv::Mat1f& frontal, const cv::Mat1b& visible, const PersonaModel& m) {
  using RowMajor = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  assert(frontal.isContinuous() && visible.isContinuous() && m.mask.isContinuous());
  const int k = m.appearance_basis.rows, n = static_cast<int>(frontal.total());
  const Eigen::Map<const RowMajor> basis(m.appearance_basis[0], k, n);
  const Eigen::Map<const Eigen::VectorXf> image(frontal[0], n);
  // The fit on the pixels the frame saw, by its normal equations (k x k, k = 4).
  Eigen::VectorXf seen(n);
  const uchar *vis = visible[0], *mask = m.mask[0];
  for (int i = 0; i < n; ++i) seen[i] = vis[i] && mask[i] ? 1.f : 0.f;
  const RowMajor weighted = basis * seen.asDiagonal();
  const Eigen::MatrixXd A = (weighted * basis.transpose()).cast<double>();
  const Eigen::VectorXd b = (weighted * image).cast<double>();
  const Eigen::RowVectorXf coef = A.ldlt().solve(b).cast<float>().transpose();
  const Eigen::RowVectorXf fit = coef * basis;
  cv::Mat1f out = frontal.clone();
  float* o = out[0];
  for (int i = 0; i < n; ++i)
    if (mask[i]) o[i] = fit[i];
  return out;
}

cv::Mat3f lift_flow(const cv::Mat2f& flow, const cv::Mat1f& depth, const CanonicalGrid& grid) {
  // grid.point(u + fx, v + fy, depth there) - grid.point(u, v, depth here), term by term:
  // the grid's x and y are linear in u and v.
  const float inv = static_cast<float>(1 / grid.px_per_cm);
  const int stride = static_cast<int>(depth.step1());
  cv::Mat3f delta(flow.size());
  for (int v = 0; v < flow.rows; ++v)
    for (int u = 0; u < flow.cols; ++u) {
      const cv::Vec2f f = flow(v, u);
      const float to =
          bilinear(depth[0], bilinear_tap(depth.size(), stride, cv::Point2f(u + f[0], v + f[1])));
      delta(v, u) = {f[0] * inv, -f[1] * inv, to - depth(v, u)};
    }
  return delta;
}

DriverFlow::DriverFlow(const PersonaModel& driver, const DriverFlowParams& params)
    : driver_(driver),
      params_(params),
      shape_(frontalization_shape(FaceShape{driver.mean_depth, driver.mask}, driver.mean_fiducials,
                                  driver.grid)),
      // DIS starts from the flow it is given when that has the image's size.
      dis_(cv::DISOpticalFlow::create(cv::DISOpticalFlow::PRESET_MEDIUM)) {
  dis_->setFinestScale(params.dis_finest_scale);
  dis_->setPatchSize(params.dis_patch_size);
  dis_->setPatchStride(params.dis_patch_stride);
  dis_->setGradientDescentIterations(params.dis_descent_iterations);
  dis_->setVariationalRefinementIterations(params.dis_refinement_iterations);
  dis_->setVariationalRefinementAlpha(static_cast<float>(params.alpha));
  driver.mask.convertTo(weight_, CV_32F, 1.0 / 255);
  cv::GaussianBlur(weight_, weight_, cv::Size(0, 0), 3.0);
}

cv::Mat2f DriverFlow::flow(const cv::Mat1f& frontal, const cv::Mat1b& visible,
                           const cv::Mat2f& init) {
  result_.projection = relight(frontal, visible, driver_);
  result_.projection.convertTo(from8_, CV_8U);
  frontal.convertTo(to8_, CV_8U);
  cv::Mat2f f = init.clone();
  dis_->calc(from8_, to8_, f);
  // Where the frame did not see the face, only the fiducials know: keep the initial flow.
  const float cap = static_cast<float>(params_.max_refinement_px);
  for (int y = 0; y < f.rows; ++y)
    for (int x = 0; x < f.cols; ++x) {
      cv::Vec2f d = visible(y, x) ? f(y, x) - init(y, x) : cv::Vec2f(0, 0);
      const float len = std::sqrt(d.dot(d));
      if (len > cap) d *= cap / len;
      f(y, x) = init(y, x) + weight_(y, x) * d;
    }
  return f;
}

const DriverFlow::Result& DriverFlow::process(const cv::Mat& frame,
                                              const std::vector<cv::Point2f>& landmarks,
                                              const Pose& pose, const Camera& camera) {
  const CanonicalGrid& grid = driver_.grid;
  Result& r = result_;
  cv::Mat2f& map = map_;
  frontal_map(pose, camera, frame.size(), shape_, grid, params_.frontalize, map, r.visible);
  // Warped first, then gray: the grid has a fraction of a frame's pixels (a 720p frame
  // converted whole costs more than the warp).
  cv::remap(frame, warped_, map, cv::noArray(), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
  cv::cvtColor(warped_, gray8_, cv::COLOR_BGR2GRAY);
  gray8_.convertTo(r.frontal, CV_32F);

  // The initial flow: the TPS taking the mean fiducials to where this frame's are on the grid.
  std::vector<cv::Point2f> mean;
  std::vector<cv::Point2f>& now = r.fiducials;
  now.clear();
  for (int i : kFiducialIndices) {
    mean.push_back(driver_.mean_fiducials[i]);
    now.push_back(invert_map(map, landmarks[i], driver_.mean_fiducials[i]));
  }
  const cv::Mat2f init = displacement_from_map(
      ThinPlateSpline(mean, now, params_.tps_lambda).map(grid.size(), params_.tps_step));

  r.flow = flow(r.frontal, r.visible, init);
  r.delta = lift_flow(r.flow, driver_.mean_depth, grid);
  return r;
}

}  // namespace persona
