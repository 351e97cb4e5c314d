// Rigid head pose from 2-D landmarks and their 3-D model points (PnP).
#pragma once

#include <vector>

#include <opencv2/core.hpp>

namespace persona {

/// A pinhole camera with square pixels.
struct Camera {
  double focal = 1;    ///< pixels
  cv::Point2d centre;  ///< principal point, pixels
  /// The camera assumed for a photo of `size`: principal point at the centre, focal length
  /// `focal_factor` x the longer side.
  static Camera for_image(cv::Size size, double focal_factor);
  cv::Matx33d matrix() const { return {focal, 0, centre.x, 0, focal, centre.y, 0, 0, 1}; }
};

/// Model (template) coordinates -> camera coordinates: X_cam = R X + t. The model is
/// +x subject's left, +y up, +z towards the camera; the camera is OpenCV's (+y down, +z
/// forwards), so a frontal face has R = diag(1, -1, -1).
struct Pose {
  cv::Matx33d R = cv::Matx33d::diag({1, -1, -1});
  cv::Vec3d t{0, 0, 50};

  cv::Vec3d to_camera(const cv::Point3f& p) const { return R * cv::Vec3d(p.x, p.y, p.z) + t; }
  cv::Point2d project(const cv::Point3f& p, const Camera& cam) const {
    const cv::Vec3d c = to_camera(p);
    return {cam.centre.x + cam.focal * c[0] / c[2], cam.centre.y + cam.focal * c[1] / c[2]};
  }
};

/// Head angles in degrees relative to frontal: yaw (about the model's vertical axis,
/// positive when the face turns towards image right), pitch (nodding, positive up) and roll.
struct HeadAngles {
  double yaw = 0, pitch = 0, roll = 0;
};
HeadAngles head_angles(const Pose& pose);
/// The pose of a head turned by these angles at translation t (inverse of head_angles).
Pose pose_from_angles(const HeadAngles& a, const cv::Vec3d& t);

/// Angle of the rotation taking a's orientation to b's, degrees.
double rotation_difference_deg(const Pose& a, const Pose& b);

/// Solves PnP (SQPnP, refined by OpenCV's Levenberg-Marquardt); with `initial`, only
/// refine_pose() runs from it (tracking). Throws std::invalid_argument for fewer than 6 points.
Pose solve_pose(const std::vector<cv::Point3f>& model, const std::vector<cv::Point2f>& image,
                const Camera& cam, const Pose* initial = nullptr);

/// The pose minimising the squared reprojection error near `pose`, by Levenberg-Marquardt
/// (OpenCV's SOLVEPNP_ITERATIVE's objective and iteration limit, to the same minimum, in a
/// quarter of its time: perf_kernels' BM_RefinePose).
Pose refine_pose(const std::vector<cv::Point3f>& model, const std::vector<cv::Point2f>& image,
                 const Camera& cam, Pose pose);

/// Image points a face in a frame of `size` can have: finite, inside the frame grown by its
/// size on every side (a face may be partly out of view), and spread both ways (the smaller
/// eigenvalue of their covariance at least 1 px^2), not collapsed onto a point or a line,
/// where PnP has no solution (OpenCV's SQPnP asserts on them).
bool plausible_image_points(const std::vector<cv::Point2f>& points, cv::Size size);

/// A pose a head in view can have: finite, the head between 1 cm and 100 m in front of the
/// camera and within 100 m of its axis (projections then stay within integer pixels).
bool plausible_pose(const Pose& pose);

/// RMS reprojection error of the points under the pose, pixels.
double reprojection_rms(const std::vector<cv::Point3f>& model,
                        const std::vector<cv::Point2f>& image, const Camera& cam, const Pose& pose);

}  // namespace persona
