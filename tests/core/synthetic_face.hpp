// Synthetic ground truth shared by the tests: the template face on the grid, and that
// face rendered into a photo at a known pose.
#pragma once

#include <limits>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "config/config.hpp"
#include "face/canonical.hpp"
#include "face/face_template.hpp"
#include "face/frontalize.hpp"
#include "geometry/pose.hpp"

namespace persona::test {

struct TemplateFixture {
  Config config = Config::load_default();
  FaceTemplate face = load_face_template(data_dir() / "template");
  CanonicalGrid grid = CanonicalGrid::from_config(config, face);
  FaceShape shape = template_shape(face, grid);
  FrontalizationShape frontal = frontalization_shape(shape, template_landmarks(face, grid), grid);
};

/// Skin of BGR colour `bgr` lit by a multiplier running from `left` to `right` across the
/// image, with blurred noise for detail (gray derivative ~2 levels a pixel at 150).
inline cv::Mat3f lit_skin(cv::Size size, cv::Vec3f bgr, unsigned seed, double left, double right) {
  cv::Mat1f noise(size);
  cv::RNG rng(seed);
  rng.fill(noise, cv::RNG::NORMAL, 0, 0.08);
  cv::GaussianBlur(noise, noise, {0, 0}, 1.0);
  cv::Mat3f out(size);
  for (int y = 0; y < size.height; ++y)
    for (int x = 0; x < size.width; ++x) {
      const float light = static_cast<float>(left + (right - left) * x / (size.width - 1));
      out(y, x) = bgr * light * (1 + noise(y, x));
    }
  return out;
}

/// A texture on the grid with detail at several scales.
inline cv::Mat3b grid_texture(cv::Size size) {
  cv::Mat3b t(size);
  for (int y = 0; y < size.height; ++y)
    for (int x = 0; x < size.width; ++x) {
      const double a =
          127 + 60 * std::sin(x * 0.21) * std::cos(y * 0.17) + 40 * std::sin((x + y) * 0.05);
      t(y, x) = cv::Vec3b(cv::saturate_cast<uchar>(a), cv::saturate_cast<uchar>(255 - a),
                          cv::saturate_cast<uchar>(80 + 0.5 * a));
    }
  return t;
}

/// Renders a textured shape into a photo by splatting every grid point (supersampled)
/// through the pose with a z-buffer: an independent path from frontalize()'s warp.
inline cv::Mat3b render_face(const FaceShape& shape, const cv::Mat3b& texture,
                             const CanonicalGrid& grid, const Pose& pose, const Camera& cam,
                             cv::Size size) {
  cv::Mat3b img(size, cv::Vec3b(40, 40, 40));
  cv::Mat1f z(size, std::numeric_limits<float>::max());
  constexpr int kSub = 4;
  for (int v = 0; v < grid.height * kSub; ++v)
    for (int u = 0; u < grid.width * kSub; ++u) {
      const cv::Point2f g(static_cast<float>(u) / kSub, static_cast<float>(v) / kSub);
      const cv::Point gi(g);  // rounds: the last subsamples of a row round past the grid
      if (gi.x >= grid.width || gi.y >= grid.height || !shape.mask(gi)) continue;
      const cv::Point3f X = grid.point(g.x, g.y, sample_depth(shape.depth, g));
      const cv::Vec3d c = pose.to_camera(X);
      const cv::Point2d p = pose.project(X, cam);
      const int px = cvRound(p.x), py = cvRound(p.y);
      if (px < 0 || py < 0 || px >= size.width || py >= size.height) continue;
      if (c[2] < z(py, px)) {
        z(py, px) = static_cast<float>(c[2]);
        img(py, px) = texture(gi);
      }
    }
  return img;
}

/// The 68 template landmarks as a camera at `pose` sees them.
inline std::vector<cv::Point2f> project_landmarks(const FrontalizationShape& s, const Pose& pose,
                                                  const Camera& cam) {
  std::vector<cv::Point2f> out;
  for (const auto& X : s.landmarks3d) out.push_back(cv::Point2f(pose.project(X, cam)));
  return out;
}

}  // namespace persona::test
