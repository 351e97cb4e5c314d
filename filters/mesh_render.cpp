#include "filters/mesh_render.hpp"

#include "face/landmarks.hpp"
#include "geometry/rigid_align.hpp"

namespace persona {

cv::Mat3f grid_point_normals(const cv::Mat3f& points) {
  cv::Mat3f n(points.size());
  const int W = points.cols, H = points.rows;
  for (int v = 0; v < H; ++v)
    for (int u = 0; u < W; ++u) {
      const cv::Vec3f ds = points(v, std::min(u + 1, W - 1)) - points(v, std::max(u - 1, 0));
      const cv::Vec3f dt = points(std::min(v + 1, H - 1), u) - points(std::max(v - 1, 0), u);
      // Rows grow downwards, so dt x ds points towards +z for a frontal surface.
      const cv::Vec3f c = dt.cross(ds);
      const float len = static_cast<float>(cv::norm(c));
      n(v, u) = len > 0 ? c / len : cv::Vec3f(0, 0, 1);
    }
  return n;
}

MeshRenderStage::MeshRenderStage(const PersonaModel& puppet, const PersonaModel& driver,
                                 const NoFaceParams& no_face)
    : puppet_(puppet), held_(no_face) {
  to_driver_ = puppet_to_driver(puppet, driver);
}

Pose puppet_to_driver(const PersonaModel& puppet, const PersonaModel& driver) {
  const auto p = lift(puppet.mean_fiducials, puppet.mean_depth, puppet.grid);
  const auto d = lift(driver.mean_fiducials, driver.mean_depth, driver.grid);
  std::vector<cv::Point3f> from, to;
  for (int i : kFiducialIndices) from.push_back(p[i]), to.push_back(d[i]);
  return rigid_align(from, to);
}

FrameFormat MeshRenderStage::configure(const FrameFormat& input) {
  mesh_ = grid_mesh(puppet_.mean_depth, puppet_.mask, puppet_.grid);
  base_ = grid_points(puppet_.mean_depth, puppet_.grid);
  vertices_.resize(mesh_.vertices.size());
  normals_.resize(mesh_.vertices.size());
  held_.configure(input.fps);
  return input;
}

void MeshRenderStage::process(FrameRecord& frame) {
  if (!frame.pose || frame.puppet_displacement.empty()) {
    if (!held_.alters()) return;  // the driver's frame as it is: no copy
    cv::Mat3b panel = cv::Mat3b(frame.image).clone();
    held_.show(panel);
    frame.image = panel;
    return;
  }
  const cv::Mat3f deformed = base_ + frame.puppet_displacement;
  const cv::Mat3f n = grid_point_normals(deformed);
  for (size_t i = 0; i < mesh_.vertices.size(); ++i) {
    const cv::Point p(mesh_.grid_uv[i]);
    const cv::Vec3f& v = deformed(p);
    const cv::Vec3f& nv = n(p);
    vertices_[i] = {v[0], v[1], v[2]};
    normals_[i] = {nv[0], nv[1], nv[2]};
  }
  raster_.render_shaded(vertices_, mesh_.triangles, normals_, Light{},
                        compose(to_driver_, *frame.pose), frame.camera, frame.image.size());
  // Composite by coverage inside the region the render touched.
  const cv::Rect r = raster_.bounds() & cv::Rect(0, 0, frame.image.cols, frame.image.rows);
  cv::Mat out = frame.image.clone();
  const cv::Mat3b colour = raster_.colour();
  const cv::Mat1f& cov = raster_.coverage();
  for (int y = r.y; y < r.y + r.height; ++y)
    for (int x = r.x; x < r.x + r.width; ++x) {
      const float a = cov(y, x);
      if (a <= 0) continue;
      cv::Vec3b& o = out.at<cv::Vec3b>(y, x);
      const cv::Vec3b c = colour(y, x);
      for (int k = 0; k < 3; ++k) o[k] = cv::saturate_cast<uchar>(a * c[k] + (1 - a) * o[k]);
    }
  frame.image = out;
  if (held_.keeps() && !r.empty()) {
    cv::Mat3f c;
    colour(r).convertTo(c, CV_32F);
    held_.keep(r, c, cov(r));
  }
}

}  // namespace persona
