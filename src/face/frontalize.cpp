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
  // Project every grid point of the shape into the photo: the frontal warp. In float, a
  // row at a time (1e-4 px at a face's distance; the grid's x is linear along a row).
  const int W = grid.width, H = grid.height;
  map.create(H, W);
  cv::Mat1f cam_depth(H, W);
  cv::Mat1i cells(H, W);
  const cv::Matx33f R(pose.R);
  const cv::Vec3f t(pose.t), rt = R.t() * t;
  const float focal = static_cast<float>(camera.focal);
  const float cx0 = static_cast<float>(camera.centre.x), cy0 = static_cast<float>(camera.centre.y);
  const float ppc = static_cast<float>(grid.px_per_cm), ou = static_cast<float>(grid.origin_u);
  const float min_facing = static_cast<float>(params.min_facing);
  // Visibility z-buffer in photo space, on cells about two grid steps wide so the projected
  // grid has no holes (the step at the face's centre); a point is hidden when something is
  // nearer in its cell.
  const auto projected = [&](int u, int v) {
    return pose.project(grid.point(float(u), float(v), shape.shape.depth(v, u)), camera);
  };
  const double step_px = cv::norm(projected(W / 2 + 1, H / 2) - projected(W / 2, H / 2));
  const float cell = static_cast<float>(std::max(1.0, 2.0 * step_px)), inv_cell = 1 / cell;
  const int cw = static_cast<int>(image_size.width * inv_cell) + 1;
  const int ch = static_cast<int>(image_size.height * inv_cell) + 1;
  const float max_x = image_size.width - 1.f, max_y = image_size.height - 1.f;
  cv::parallel_for_(cv::Range(0, H), [&](const cv::Range& rows) {
    for (int v = rows.start; v < rows.end; ++v) {
      const float y = static_cast<float>((grid.origin_v - v) / grid.px_per_cm);
      const float a0 = R(0, 1) * y + t[0], a1 = R(1, 1) * y + t[1], a2 = R(2, 1) * y + t[2];
      const float* depth = shape.shape.depth[v];
      const uchar* mask = shape.shape.mask[v];
      const cv::Vec3f* normal = shape.normals[v];
      cv::Vec2f* m = map[v];
      float* z_out = cam_depth[v];
      int* cell_out = cells[v];
      for (int u = 0; u < W; ++u) {
        const float x = (u - ou) / ppc, z = depth[u];
        const float c0 = R(0, 0) * x + R(0, 2) * z + a0;
        const float c1 = R(1, 0) * x + R(1, 2) * z + a1;
        const float c2 = R(2, 0) * x + R(2, 2) * z + a2;
        const float inv = 1 / c2;
        const float px = cx0 + focal * c0 * inv, py = cy0 + focal * c1 * inv;
        m[u] = {px, py};
        z_out[u] = c2;
        // Facing the camera: cos = -(R n).c / |c|, and (R n).c = n.(X + R^T t).
        const cv::Vec3f& n = normal[u];
        const float nc = n[0] * (x + rt[0]) + n[1] * (y + rt[1]) + n[2] * (z + rt[2]);
        const bool facing = -nc > min_facing * std::sqrt(c0 * c0 + c1 * c1 + c2 * c2);
        // The z-buffer cell of a mask point inside the image; -1 for no cell, -2 for a
        // point that has a cell but cannot be seen (it still hides what is behind it).
        int cell_index = -1;
        if (mask[u] && px >= 0 && py >= 0) {
          const int ix = static_cast<int>(px * inv_cell), iy = static_cast<int>(py * inv_cell);
          if (ix < cw && iy < ch) cell_index = iy * cw + ix;
        }
        cell_out[u] = cell_index >= 0 && !(facing && px <= max_x && py <= max_y) ? -2 - cell_index
                                                                                 : cell_index;
      }
    }
  });
  std::vector<float> zbuf(static_cast<size_t>(cw) * ch, std::numeric_limits<float>::max());
  const int* at = cells[0];
  const float* z = cam_depth[0];
  for (int i = 0; i < W * H; ++i) {
    const int c = at[i] >= 0 ? at[i] : -2 - at[i];
    if (at[i] != -1) zbuf[c] = std::min(zbuf[c], z[i]);
  }
  visible.create(H, W);
  uchar* vis = visible[0];
  const float tol = static_cast<float>(params.occlusion_tolerance_cm);
  for (int i = 0; i < W * H; ++i) vis[i] = at[i] >= 0 && z[i] <= zbuf[at[i]] + tol ? 255 : 0;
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
