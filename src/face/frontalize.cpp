#include "face/frontalize.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <limits>

#include <opencv2/core/utility.hpp>

#include "face/landmarks.hpp"
#include "geometry/bilinear.hpp"

namespace persona {
FrontalizeParams FrontalizeParams::from_config(const Config& cfg) {
  FrontalizeParams p;
  p.focal_factor = cfg.real("frontalize.focal_factor", 0.2, 10.0);
  p.min_facing = cfg.real("frontalize.min_facing", -1.0, 1.0);
  p.occlusion_tolerance_cm = cfg.real("frontalize.occlusion_tolerance_cm", 0.0, 10.0);
  return p;
}

FrontalizationShape frontalization_shape(const FaceShape& shape,
                                         const std::vector<cv::Point2f>& grid_landmarks,
                                         const CanonicalGrid& grid) {
  FrontalizationShape s;
  s.shape = shape;
  s.normals = shape_normals(shape.depth, grid);
  s.landmarks = grid_landmarks;
  s.landmarks3d = lift(grid_landmarks, shape.depth, grid);
  return s;
}

cv::Point2f invert_map(const cv::Mat2f& map, cv::Point2f point, cv::Point2f p) {
  for (int it = 0; it < 8; ++it) {
    const cv::Vec2f m = bilinear(map, p);
    const cv::Vec2f r(point.x - m[0], point.y - m[1]);
    if (r.dot(r) < 1e-6f) break;
    // Jacobian of the map by central differences over one grid pixel.
    const cv::Vec2f du =
        (bilinear(map, p + cv::Point2f(0.5f, 0)) - bilinear(map, p - cv::Point2f(0.5f, 0)));
    const cv::Vec2f dv =
        (bilinear(map, p + cv::Point2f(0, 0.5f)) - bilinear(map, p - cv::Point2f(0, 0.5f)));
    const float det = du[0] * dv[1] - du[1] * dv[0];
    if (std::abs(det) < 1e-9f) break;
    p.x += (dv[1] * r[0] - dv[0] * r[1]) / det;
    p.y += (-du[1] * r[0] + du[0] * r[1]) / det;
    p.x = std::clamp(p.x, 0.f, map.cols - 1.f);
    p.y = std::clamp(p.y, 0.f, map.rows - 1.f);
  }
  return p;
}

void frontal_map(const Pose& pose, const Camera& camera, cv::Size image_size,
                 const FrontalizationShape& shape, const CanonicalGrid& grid,
                 const FrontalizeParams& params, cv::Mat2f& map, cv::Mat1b& visible) {
  // Project every grid point of the shape into the photo: the frontal warp.
  const int W = grid.width, H = grid.height;
  map.create(H, W);
  cv::Mat1f cam_depth(H, W);
  cv::Mat1b facing(H, W);
  cv::parallel_for_(cv::Range(0, H), [&](const cv::Range& rows) {
    for (int v = rows.start; v < rows.end; ++v)
      for (int u = 0; u < W; ++u) {
        const cv::Point3f X = grid.point(u, v, shape.shape.depth(v, u));
        const cv::Vec3d c = pose.to_camera(X);
        map(v, u) = {static_cast<float>(camera.centre.x + camera.focal * c[0] / c[2]),
                     static_cast<float>(camera.centre.y + camera.focal * c[1] / c[2])};
        cam_depth(v, u) = static_cast<float>(c[2]);
        const cv::Vec3f n = shape.normals(v, u);
        const cv::Vec3d nc = pose.R * cv::Vec3d(n[0], n[1], n[2]);
        const double cosang = -nc.dot(c) / cv::norm(c);
        facing(v, u) = cosang > params.min_facing ? 255 : 0;
      }
  });

  // Visibility z-buffer in photo space, on cells about two grid steps wide so the
  // projected grid has no holes; a point is hidden when something is nearer in its cell.
  const cv::Vec2f step = map(H / 2, W / 2 + 1) - map(H / 2, W / 2);
  const double cell = std::max(1.0, 2.0 * cv::norm(step));
  const int cw = static_cast<int>(image_size.width / cell) + 1;
  const int ch = static_cast<int>(image_size.height / cell) + 1;
  cv::Mat1f zbuf(ch, cw, std::numeric_limits<float>::max());
  auto cell_of = [&](cv::Vec2f p, int& cx, int& cy) {
    cx = static_cast<int>(std::floor(p[0] / cell));
    cy = static_cast<int>(std::floor(p[1] / cell));
    return cx >= 0 && cy >= 0 && cx < cw && cy < ch;
  };
  for (int v = 0; v < H; ++v)
    for (int u = 0; u < W; ++u) {
      int cx, cy;
      if (shape.shape.mask(v, u) && cell_of(map(v, u), cx, cy))
        zbuf(cy, cx) = std::min(zbuf(cy, cx), cam_depth(v, u));
    }
  visible = cv::Mat1b::zeros(H, W);
  const float tol = static_cast<float>(params.occlusion_tolerance_cm);
  for (int v = 0; v < H; ++v)
    for (int u = 0; u < W; ++u) {
      int cx, cy;
      const cv::Vec2f p = map(v, u);
      if (shape.shape.mask(v, u) && facing(v, u) && cell_of(p, cx, cy) &&
          p[0] <= image_size.width - 1 && p[1] <= image_size.height - 1 &&
          cam_depth(v, u) <= zbuf(cy, cx) + tol)
        visible(v, u) = 255;
    }
}

Frontalization frontalize(const std::vector<cv::Point2f>& landmarks, cv::Size image_size,
                          const FrontalizationShape& shape, const CanonicalGrid& grid,
                          const FrontalizeParams& params) {
  assert(landmarks.size() == static_cast<size_t>(kLandmarks));
  Frontalization f;
  f.camera = Camera::for_image(image_size, params.focal_factor);

  std::vector<cv::Point3f> model;
  std::vector<cv::Point2f> image;
  for (int i : kFiducialIndices) {
    model.push_back(shape.landmarks3d[i]);
    image.push_back(landmarks[i]);
  }
  f.pose = solve_pose(model, image, f.camera);
  const double iod = cv::norm(landmarks[ibug::kRightEyeOuter] - landmarks[ibug::kLeftEyeOuter]);
  f.fit_error = reprojection_rms(model, image, f.camera, f.pose) / std::max(iod, 1.0);

  frontal_map(f.pose, f.camera, image_size, shape, grid, params, f.map, f.visible);

  f.fiducials.resize(kLandmarks);
  for (int i = 0; i < kLandmarks; ++i)
    f.fiducials[i] = invert_map(f.map, landmarks[i], shape.landmarks[i]);
  return f;
}

}  // namespace persona
