#include "geometry/rigid_align.hpp"

#include <stdexcept>

#include <Eigen/Dense>

namespace persona {

Pose rigid_align(const std::vector<cv::Point3f>& from, const std::vector<cv::Point3f>& to) {
  if (from.size() != to.size() || from.size() < 3)
    throw std::invalid_argument("rigid_align: need >= 3 matching points");
  const int n = static_cast<int>(from.size());
  Eigen::Matrix3Xd a(3, n), b(3, n);
  for (int i = 0; i < n; ++i) {
    a.col(i) << from[i].x, from[i].y, from[i].z;
    b.col(i) << to[i].x, to[i].y, to[i].z;
  }
  const Eigen::Vector3d ca = a.rowwise().mean(), cb = b.rowwise().mean();
  const Eigen::Matrix3d H = (a.colwise() - ca) * (b.colwise() - cb).transpose();
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(H, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
  // A reflection is not a motion: flip the weakest axis when the SVD proposes one.
  D(2, 2) = (svd.matrixV() * svd.matrixU().transpose()).determinant() < 0 ? -1 : 1;
  const Eigen::Matrix3d R = svd.matrixV() * D * svd.matrixU().transpose();
  const Eigen::Vector3d t = cb - R * ca;
  Pose p;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) p.R(r, c) = R(r, c);
  p.t = {t[0], t[1], t[2]};
  return p;
}

Pose compose(const Pose& a, const Pose& b) {
  Pose p;
  p.R = b.R * a.R;
  p.t = b.R * a.t + b.t;
  return p;
}

}  // namespace persona
