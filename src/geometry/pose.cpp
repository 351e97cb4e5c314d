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

namespace {

// exp([w]x): the rotation by |w| about w (cv::Rodrigues, through its general interface, made
// refine_pose() half as slow again: 28 against 18.5 us in BM_RefinePose).
cv::Matx33d rotation_exp(const cv::Vec3d& w) {
  const double theta = cv::norm(w);
  if (theta < 1e-12) return cv::Matx33d::eye();
  const cv::Vec3d k = w / theta;
  const cv::Matx33d K(0, -k[2], k[1], k[2], 0, -k[0], -k[1], k[0], 0);
  return cv::Matx33d::eye() + std::sin(theta) * K + (1 - std::cos(theta)) * (K * K);
}

// The sum of the squared reprojection errors, px^2.
double reprojection_cost(const std::vector<cv::Point3f>& model,
                         const std::vector<cv::Point2f>& image, const Camera& cam,
                         const Pose& pose) {
  double sum = 0;
  for (size_t i = 0; i < model.size(); ++i) {
    const cv::Point2d d = pose.project(model[i], cam) - cv::Point2d(image[i]);
    sum += d.dot(d);
  }
  return sum;
}

}  // namespace

Pose refine_pose(const std::vector<cv::Point3f>& model, const std::vector<cv::Point2f>& image,
                 const Camera& cam, Pose pose) {
  // Levenberg-Marquardt on the squared reprojection error (OpenCV's SOLVEPNP_ITERATIVE's
  // objective), the rotation updated on the left (R <- exp([w]x) R: the Jacobian of a camera
  // point R X + t is [R X]x^T in w and I in t), with at most its 20 iterations.
  double cost = reprojection_cost(model, image, cam, pose), damping = 1e-3;
  for (int it = 0; it < 20; ++it) {
    cv::Matx66d JtJ = cv::Matx66d::zeros();
    cv::Vec6d Jtr = cv::Vec6d::all(0);
    for (size_t i = 0; i < model.size(); ++i) {
      const cv::Vec3d p = pose.R * cv::Vec3d(model[i].x, model[i].y, model[i].z);
      const cv::Vec3d c = p + pose.t;
      const double iz = 1 / c[2], f = cam.focal;
      const double r[2] = {cam.centre.x + f * c[0] * iz - image[i].x,
                           cam.centre.y + f * c[1] * iz - image[i].y};
      // d(u, v)/d(camera point), then through the update: p x a for w, a for t.
      const cv::Vec3d a[2] = {{f * iz, 0, -f * c[0] * iz * iz}, {0, f * iz, -f * c[1] * iz * iz}};
      for (int k = 0; k < 2; ++k) {
        const cv::Vec3d dw = p.cross(a[k]);
        const cv::Vec6d j(dw[0], dw[1], dw[2], a[k][0], a[k][1], a[k][2]);
        JtJ += j * j.t();
        Jtr += r[k] * j;
      }
    }
    // Damped steps until one lowers the cost (or the damping grows absurd: at the minimum).
    bool improved = false;
    double change = 0;
    while (!improved && damping < 1e12) {
      cv::Matx66d A = JtJ;
      for (int k = 0; k < 6; ++k) A(k, k) *= 1 + damping;
      cv::Vec6d step;
      if (!cv::solve(A, -Jtr, step, cv::DECOMP_CHOLESKY)) break;
      Pose next = pose;
      next.R = rotation_exp({step[0], step[1], step[2]}) * pose.R;
      next.t = pose.t + cv::Vec3d(step[3], step[4], step[5]);
      const double next_cost = reprojection_cost(model, image, cam, next);
      if (next_cost < cost) {
        change = cost - next_cost;
        pose = next, cost = next_cost, damping /= 10, improved = true;
      } else {
        damping *= 10;
      }
    }
    if (!improved || change <= 1e-12 * cost) break;
  }
  return pose;
}

Pose solve_pose(const std::vector<cv::Point3f>& model, const std::vector<cv::Point2f>& image,
                const Camera& cam, const Pose* initial) {
  if (model.size() != image.size() || model.size() < 6)
    throw std::invalid_argument("solve_pose: need >= 6 matching 2-D/3-D points");
  // Tracking: from the last frame's pose, by our refinement (a frame's budget is a few ms).
  if (initial) return refine_pose(model, image, cam, *initial);
  // A photo or a first frame: SQPnP, refined by OpenCV's LM. The model builder's poses stay
  // OpenCV's: ours reach the same minimum on synthetic views (test_pose_stage.cpp), but built
  // with them the held-out Obama models moved the self-reenactment by -0.23 (clip12) to
  // +0.19 dB (clip03), a sensitivity of the builder not yet understood.
  cv::Mat rvec, tvec;
  cv::solvePnP(model, image, cam.matrix(), cv::noArray(), rvec, tvec, false, cv::SOLVEPNP_SQPNP);
  cv::solvePnP(model, image, cam.matrix(), cv::noArray(), rvec, tvec, true, cv::SOLVEPNP_ITERATIVE);
  cv::Mat R;
  cv::Rodrigues(rvec, R);
  Pose p;
  p.R = cv::Matx33d(R);
  p.t = cv::Vec3d(tvec);
  return p;
}

bool plausible_image_points(const std::vector<cv::Point2f>& points, cv::Size size) {
  if (points.empty()) return false;
  double mx = 0, my = 0;
  for (const cv::Point2f& p : points) {
    if (!std::isfinite(p.x) || !std::isfinite(p.y) || p.x < -size.width || p.x > 2.0 * size.width ||
        p.y < -size.height || p.y > 2.0 * size.height)
      return false;
    mx += p.x;
    my += p.y;
  }
  const double n = static_cast<double>(points.size());
  mx /= n;
  my /= n;
  double a = 0, b = 0, c = 0;
  for (const cv::Point2f& p : points) {
    a += (p.x - mx) * (p.x - mx);
    b += (p.x - mx) * (p.y - my);
    c += (p.y - my) * (p.y - my);
  }
  a /= n, b /= n, c /= n;
  const double smaller = (a + c) / 2 - std::sqrt((a - c) * (a - c) / 4 + b * b);
  return smaller >= 1.0;
}

bool plausible_pose(const Pose& pose) {
  for (int i = 0; i < 9; ++i)
    if (!std::isfinite(pose.R.val[i])) return false;
  constexpr double kFar = 1e4;  // cm
  return pose.t[2] > 1 && pose.t[2] < kFar && std::abs(pose.t[0]) < kFar &&
         std::abs(pose.t[1]) < kFar;
}

double reprojection_rms(const std::vector<cv::Point3f>& model,
                        const std::vector<cv::Point2f>& image, const Camera& cam,
                        const Pose& pose) {
  return std::sqrt(reprojection_cost(model, image, cam, pose) / std::max<size_t>(1, model.size()));
}

}  // namespace persona
