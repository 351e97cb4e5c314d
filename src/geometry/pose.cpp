#include "geometry/pose.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include <opencv2/calib3d.hpp>

namespace persona {
namespace {

const cv::Matx33d kFlip = cv::Matx33d::diag({1, -1, -1});  // model axes -> camera axes
constexpr double kDeg = 180.0 / CV_PI;

cv::Matx33d rot_x(double a) {
  return {1, 0, 0, 0, std::cos(a), -std::sin(a), 0, std::sin(a), std::cos(a)};
}
cv::Matx33d rot_y(double a) {
  return {std::cos(a), 0, std::sin(a), 0, 1, 0, -std::sin(a), 0, std::cos(a)};
}
cv::Matx33d rot_z(double a) {
  return {std::cos(a), -std::sin(a), 0, std::sin(a), std::cos(a), 0, 0, 0, 1};
}

}  // namespace

Camera Camera::for_image(cv::Size size, double focal_factor) {
  Camera c;
  c.focal = focal_factor * std::max(size.width, size.height);
  c.centre = {(size.width - 1) / 2.0, (size.height - 1) / 2.0};
  return c;
}

// The head rotation H in model axes is R = kFlip * H, with H = Ry(yaw) Rx(-pitch) Rz(roll).
HeadAngles head_angles(const Pose& pose) {
  const cv::Matx33d H = kFlip.t() * pose.R;
  HeadAngles a;
  a.pitch = -std::asin(std::clamp(-H(1, 2), -1.0, 1.0)) * kDeg;
  a.yaw = std::atan2(H(0, 2), H(2, 2)) * kDeg;
  a.roll = std::atan2(H(1, 0), H(1, 1)) * kDeg;
  return a;
}

Pose pose_from_angles(const HeadAngles& a, const cv::Vec3d& t) {
  Pose p;
  p.R = kFlip * rot_y(a.yaw / kDeg) * rot_x(-a.pitch / kDeg) * rot_z(a.roll / kDeg);
  p.t = t;
  return p;
}

double rotation_difference_deg(const Pose& a, const Pose& b) {
  const cv::Matx33d d = a.R.t() * b.R;
  const double c = std::clamp((cv::trace(d) - 1) / 2, -1.0, 1.0);
  return std::acos(c) * kDeg;
}

Pose solve_pose(const std::vector<cv::Point3f>& model, const std::vector<cv::Point2f>& image,
                const Camera& cam, const Pose* initial) {
  if (model.size() != image.size() || model.size() < 6)
    throw std::invalid_argument("solve_pose: need >= 6 matching 2-D/3-D points");
  cv::Mat rvec, tvec;
  if (initial) {
    cv::Rodrigues(cv::Mat(initial->R), rvec);
    tvec = cv::Mat(initial->t).clone();
  } else {
    cv::solvePnP(model, image, cam.matrix(), cv::noArray(), rvec, tvec, false, cv::SOLVEPNP_SQPNP);
  }
  cv::solvePnP(model, image, cam.matrix(), cv::noArray(), rvec, tvec, true, cv::SOLVEPNP_ITERATIVE);
  cv::Mat R;
  cv::Rodrigues(rvec, R);
  Pose p;
  p.R = cv::Matx33d(R);
  p.t = cv::Vec3d(tvec);
  return p;
}

double reprojection_rms(const std::vector<cv::Point3f>& model,
                        const std::vector<cv::Point2f>& image, const Camera& cam,
                        const Pose& pose) {
  double sum = 0;
  for (size_t i = 0; i < model.size(); ++i) {
    const cv::Point2d d = pose.project(model[i], cam) - cv::Point2d(image[i]);
    sum += d.dot(d);
  }
  return std::sqrt(sum / std::max<size_t>(1, model.size()));
}

}  // namespace persona
