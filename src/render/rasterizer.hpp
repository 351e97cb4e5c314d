// Perspective rendering of a triangle mesh under a pinhole camera and a rigid pose (DESIGN
// §4.7): z-buffered, perspective-correct, textured or shaded, with an anti-aliased coverage
// mask. Colour and depth are sampled at pixel centres (top-left fill rule, so shared edges are
// drawn once); coverage comes from 16 sub-samples of the union of the triangles, evaluated
// only on pixels at the edge of the centre-sampled mask (elsewhere it is exactly 0 or 1).
#pragma once

#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

#include "geometry/pose.hpp"
#include "geometry/rasterize.hpp"

namespace persona {

struct RasterOptions {
  bool cull_back_faces = true;  ///< skip triangles seen from behind (model winding: CCW from +z)
  double near = 1;  ///< triangles with a vertex nearer than this (camera z, cm) are rejected
};

/// A directional light in camera coordinates plus ambient, over a uniform albedo.
struct Light {
  cv::Vec3f towards_light = cv::normalize(cv::Vec3f(-0.3f, -0.4f, -1.f));  ///< upper left, front
  float ambient = 0.25f;
  float diffuse = 0.75f;
  cv::Vec3f albedo{200, 200, 200};  ///< BGR, 0-255
};

/// Holds the output and scratch buffers, reused across frames. Outside bounds() every output
/// is zero; one object renders one frame at a time.
class Rasterizer {
 public:
  /// Textured: `uv` holds each vertex's texture position (column, row, pixel centres at
  /// integers), looked up bilinearly in `texture`: CV_8UC3, or float as CV_32FC3 or CV_32FC4
  /// (BGR and an unused channel: each tap one vector load, the same colour as CV_32FC3).
  /// The colour output is CV_8UC3 or CV_32FC3 accordingly. Throws std::invalid_argument for
  /// mismatched sizes or another type.
  void render(const std::vector<cv::Point3f>& vertices, const std::vector<cv::Vec3i>& triangles,
              const std::vector<cv::Point2f>& uv, const cv::Mat& texture, const Pose& pose,
              const Camera& camera, cv::Size size, const RasterOptions& options = {});

  /// Shaded (Lambert + ambient) with per-vertex model-frame normals; colour is CV_8UC3.
  void render_shaded(const std::vector<cv::Point3f>& vertices,
                     const std::vector<cv::Vec3i>& triangles,
                     const std::vector<cv::Point3f>& normals, const Light& light, const Pose& pose,
                     const Camera& camera, cv::Size size, const RasterOptions& options = {});

  /// BGR colour of the nearest surface; at partly covered pixels whose centre no triangle
  /// covers, the mean of the covered neighbours (so colour x coverage composites cleanly).
  const cv::Mat& colour() const { return colour_; }
  /// Fraction of each pixel the mesh covers, 0-1 in steps of 1/16.
  const cv::Mat1f& coverage() const { return coverage_; }
  /// The depth buffer: 1 / camera z of the nearest surface at each covered pixel centre, 0
  /// elsewhere (screen-linear, so this is what the z-test compares).
  const cv::Mat1f& inverse_depth() const { return inv_depth_; }
  /// The pixels the last render may have touched.
  cv::Rect bounds() const { return bounds_; }

 private:
  struct Projected {
    SnappedPoint p;
    float inv_z = 0;  ///< 0 when rejected (behind the near plane or outside the guard band)
  };
  void begin(const std::vector<cv::Point3f>& vertices, const std::vector<cv::Vec3i>& triangles,
             const Pose& pose, const Camera& camera, cv::Size size, int type,
             const RasterOptions& options);
  /// The pixels of `band` the triangle may reach (centres within `margin` of its bounding box),
  /// empty when a vertex was rejected.
  cv::Rect bounds_of(const cv::Vec3i& t, cv::Rect band, int margin) const;
  /// The triangle as it would be drawn, or false when it is degenerate or culled.
  bool setup(const cv::Vec3i& t, ScreenTriangle& tri) const;
  /// shade(t) gives triangle t's colour as a function of its perspective-correct
  /// barycentric weights, (b0, b1, b2) -> Pixel.
  template <class Pixel, class Shade>
  void draw(const std::vector<cv::Vec3i>& triangles, Shade&& shade);
  template <class Pixel>
  void resolve_coverage(const std::vector<cv::Vec3i>& triangles);

  cv::Mat colour_;
  cv::Mat1f coverage_, inv_depth_;
  cv::Rect bounds_;
  RasterOptions options_;
  std::vector<Projected> projected_;
  std::vector<cv::Vec3f> normals_;  // camera frame
  cv::Mat1b hit_, edge_, dilated_;  // scratch for the coverage pass
  cv::Mat_<std::uint16_t> samples_;
  std::vector<cv::Point> edge_pixels_;    // the coverage pass's pixels, row by row
  std::vector<std::uint8_t> edge_tiles_;  // per tile: holds any of them
  cv::Size tiles_;                        // tiles over bounds_
  std::vector<std::vector<int>> bins_;    // triangles reaching each tile
};

}  // namespace persona
