#include "face/frontalize.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>

#include <opencv2/core/utility.hpp>

#include "face/landmarks.hpp"
#include "geometry/bilinear.hpp"
#include "math/simd_dispatch.hpp"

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

namespace {

// What a row of frontal_map()'s projection needs.
struct Projection {
  cv::Matx33f R;
  cv::Vec3f t, rt;  // rt = R^T t
  float focal, cx, cy, px_per_cm, origin_u, min_facing;
  float inv_cell, max_x, max_y;  // z-buffer cells per photo px; the photo's last pixel
  int cw, ch;                    // z-buffer cells across and down
};

// Grid row v, pixels [begin, end): the photo position, the camera depth, and the z-buffer cell
// of each point (-1 for no cell, -2 - cell for a point that has a cell but cannot be seen: it
// still hides what is behind it).
void project_row(const Projection& P, const FrontalizationShape& shape, float y, int v, int begin,
                 int end, cv::Vec2f* m, float* z_out, int* cell_out) {
  const cv::Matx33f& R = P.R;
  const float a0 = R(0, 1) * y + P.t[0], a1 = R(1, 1) * y + P.t[1], a2 = R(2, 1) * y + P.t[2];
  const float* depth = shape.shape.depth[v];
  const uchar* mask = shape.shape.mask[v];
  const cv::Vec3f* normal = shape.normals[v];
  for (int u = begin; u < end; ++u) {
    const float x = (u - P.origin_u) / P.px_per_cm, z = depth[u];
    const float c0 = R(0, 0) * x + R(0, 2) * z + a0;
    const float c1 = R(1, 0) * x + R(1, 2) * z + a1;
    const float c2 = R(2, 0) * x + R(2, 2) * z + a2;
    const float inv = 1 / c2;
    const float px = P.cx + P.focal * c0 * inv, py = P.cy + P.focal * c1 * inv;
    m[u] = {px, py};
    z_out[u] = c2;
    // Facing the camera: cos = -(R n).c / |c|, and (R n).c = n.(X + R^T t).
    const cv::Vec3f& n = normal[u];
    const float nc = n[0] * (x + P.rt[0]) + n[1] * (y + P.rt[1]) + n[2] * (z + P.rt[2]);
    const bool facing = -nc > P.min_facing * std::sqrt(c0 * c0 + c1 * c1 + c2 * c2);
    // A mask point inside the z-buffer's cells (compared in float: a point far off the photo
    // would overflow an int).
    const float sx = px * P.inv_cell, sy = py * P.inv_cell;
    int cell = -1;
    if (mask[u] && px >= 0 && py >= 0 && sx < P.cw && sy < P.ch)
      cell = static_cast<int>(sy) * P.cw + static_cast<int>(sx);
    cell_out[u] = cell >= 0 && !(facing && px <= P.max_x && py <= P.max_y) ? -2 - cell : cell;
  }
}

#if PERSONA_X86_INTRINSICS
PERSONA_AVX2_EXACT inline __m256 all(float f) {
  return _mm256_set1_ps(f);
}

// project_row() eight points at a time, in its arithmetic and order (bit-identical).
PERSONA_AVX2_EXACT void project_row_avx2(const Projection& P, const FrontalizationShape& shape,
                                         float y, int v, int begin, int end, cv::Vec2f* m,
                                         float* z_out, int* cell_out) {
  const cv::Matx33f& R = P.R;
  const float a0 = R(0, 1) * y + P.t[0], a1 = R(1, 1) * y + P.t[1], a2 = R(2, 1) * y + P.t[2];
  const float* depth = shape.shape.depth[v];
  const uchar* mask = shape.shape.mask[v];
  const float* normal = shape.normals[v][0].val;
  const __m256 r00 = all(R(0, 0)), r02 = all(R(0, 2)), r10 = all(R(1, 0)), r12 = all(R(1, 2));
  const __m256 r20 = all(R(2, 0)), r22 = all(R(2, 2));
  const __m256 ou = all(P.origin_u), ppc = all(P.px_per_cm), focal = all(P.focal);
  const __m256 ny = all(y + P.rt[1]), zero = _mm256_setzero_ps();
  const __m256i lanes = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
  const __m256i thirds = _mm256_setr_epi32(0, 3, 6, 9, 12, 15, 18, 21);
  int u = begin;
  for (; u + 8 <= end; u += 8) {
    const __m256 col = _mm256_cvtepi32_ps(_mm256_add_epi32(_mm256_set1_epi32(u), lanes));
    const __m256 x = _mm256_div_ps(_mm256_sub_ps(col, ou), ppc);
    const __m256 z = _mm256_loadu_ps(depth + u);
    const __m256 c0 =
        _mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(r00, x), _mm256_mul_ps(r02, z)), all(a0));
    const __m256 c1 =
        _mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(r10, x), _mm256_mul_ps(r12, z)), all(a1));
    const __m256 c2 =
        _mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(r20, x), _mm256_mul_ps(r22, z)), all(a2));
    const __m256 inv = _mm256_div_ps(all(1.f), c2);
    const __m256 px = _mm256_add_ps(all(P.cx), _mm256_mul_ps(_mm256_mul_ps(focal, c0), inv));
    const __m256 py = _mm256_add_ps(all(P.cy), _mm256_mul_ps(_mm256_mul_ps(focal, c1), inv));
    const __m256 lo = _mm256_unpacklo_ps(px, py), hi = _mm256_unpackhi_ps(px, py);
    _mm256_storeu_ps(m[u].val, _mm256_permute2f128_ps(lo, hi, 0x20));
    _mm256_storeu_ps(m[u + 4].val, _mm256_permute2f128_ps(lo, hi, 0x31));
    _mm256_storeu_ps(z_out + u, c2);
    const float* n = normal + 3 * u;
    const __m256 nc = _mm256_add_ps(
        _mm256_add_ps(
            _mm256_mul_ps(_mm256_i32gather_ps(n, thirds, 4), _mm256_add_ps(x, all(P.rt[0]))),
            _mm256_mul_ps(_mm256_i32gather_ps(n + 1, thirds, 4), ny)),
        _mm256_mul_ps(_mm256_i32gather_ps(n + 2, thirds, 4), _mm256_add_ps(z, all(P.rt[2]))));
    const __m256 norm = _mm256_sqrt_ps(_mm256_add_ps(
        _mm256_add_ps(_mm256_mul_ps(c0, c0), _mm256_mul_ps(c1, c1)), _mm256_mul_ps(c2, c2)));
    const __m256 facing = _mm256_cmp_ps(_mm256_xor_ps(nc, all(-0.f)),
                                        _mm256_mul_ps(all(P.min_facing), norm), _CMP_GT_OQ);
    const __m256 sx = _mm256_mul_ps(px, all(P.inv_cell)), sy = _mm256_mul_ps(py, all(P.inv_cell));
    std::uint64_t mask8;
    std::memcpy(&mask8, mask + u, 8);
    const __m256 in_mask = _mm256_castsi256_ps(
        _mm256_cmpgt_epi32(_mm256_cvtepu8_epi32(_mm_cvtsi64_si128(static_cast<long long>(mask8))),
                           _mm256_setzero_si256()));
    const __m256 has_cell =
        _mm256_and_ps(_mm256_and_ps(in_mask, _mm256_and_ps(_mm256_cmp_ps(px, zero, _CMP_GE_OQ),
                                                           _mm256_cmp_ps(py, zero, _CMP_GE_OQ))),
                      _mm256_and_ps(_mm256_cmp_ps(sx, all(float(P.cw)), _CMP_LT_OQ),
                                    _mm256_cmp_ps(sy, all(float(P.ch)), _CMP_LT_OQ)));
    const __m256i cell = _mm256_blendv_epi8(
        _mm256_set1_epi32(-1),
        _mm256_add_epi32(_mm256_mullo_epi32(_mm256_cvttps_epi32(sy), _mm256_set1_epi32(P.cw)),
                         _mm256_cvttps_epi32(sx)),
        _mm256_castps_si256(has_cell));
    const __m256 seen =
        _mm256_and_ps(facing, _mm256_and_ps(_mm256_cmp_ps(px, all(P.max_x), _CMP_LE_OQ),
                                            _mm256_cmp_ps(py, all(P.max_y), _CMP_LE_OQ)));
    const __m256i hidden = _mm256_castps_si256(_mm256_andnot_ps(seen, has_cell));
    _mm256_storeu_si256(
        reinterpret_cast<__m256i*>(cell_out + u),
        _mm256_blendv_epi8(cell, _mm256_sub_epi32(_mm256_set1_epi32(-2), cell), hidden));
  }
  project_row(P, shape, y, v, u, end, m, z_out, cell_out);
}
#endif

}  // namespace

void frontal_map(const Pose& pose, const Camera& camera, cv::Size image_size,
                 const FrontalizationShape& shape, const CanonicalGrid& grid,
                 const FrontalizeParams& params, cv::Mat2f& map, cv::Mat1b& visible, bool simd) {
  // Project every grid point of the shape into the photo: the frontal warp. In float, a
  // row at a time (1e-4 px at a face's distance; the grid's x is linear along a row).
  const int W = grid.width, H = grid.height;
  map.create(H, W);
  cv::Mat1f cam_depth(H, W);
  cv::Mat1i cells(H, W);
  Projection P;
  P.R = cv::Matx33f(pose.R);
  P.t = cv::Vec3f(pose.t);
  P.rt = P.R.t() * P.t;
  P.focal = static_cast<float>(camera.focal);
  P.cx = static_cast<float>(camera.centre.x), P.cy = static_cast<float>(camera.centre.y);
  P.px_per_cm = static_cast<float>(grid.px_per_cm), P.origin_u = static_cast<float>(grid.origin_u);
  P.min_facing = static_cast<float>(params.min_facing);
  // Visibility z-buffer in photo space, on cells about two grid steps wide so the projected
  // grid has no holes (the step at the face's centre); a point is hidden when something is
  // nearer in its cell.
  const auto projected = [&](int u, int v) {
    return pose.project(grid.point(float(u), float(v), shape.shape.depth(v, u)), camera);
  };
  const double step_px = cv::norm(projected(W / 2 + 1, H / 2) - projected(W / 2, H / 2));
  const float cell = static_cast<float>(std::max(1.0, 2.0 * step_px));
  P.inv_cell = 1 / cell;
  P.cw = static_cast<int>(image_size.width * P.inv_cell) + 1;
  P.ch = static_cast<int>(image_size.height * P.inv_cell) + 1;
  P.max_x = image_size.width - 1.f, P.max_y = image_size.height - 1.f;
  auto* const row = PERSONA_KERNEL(simd, project_row_avx2, project_row);
  cv::parallel_for_(cv::Range(0, H), [&](const cv::Range& rows) {
    for (int v = rows.start; v < rows.end; ++v)
      row(P, shape, static_cast<float>((grid.origin_v - v) / grid.px_per_cm), v, 0, W, map[v],
          cam_depth[v], cells[v]);
  });
  const int cw = P.cw, ch = P.ch;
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
