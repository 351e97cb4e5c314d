#include "filters/render.hpp"

#include <algorithm>
#include <cassert>
#include <stdexcept>

#include <opencv2/imgproc.hpp>

#include "face/landmarks.hpp"
#include "geometry/rigid_align.hpp"

namespace persona {

RenderParams RenderParams::from_config(const Config& cfg, const std::string& mode) {
  RenderParams p;
  if (mode == "face")
    p.mode = OutputMode::face;
  else if (mode == "composite")
    p.mode = OutputMode::composite;
  else if (mode == "side-by-side")
    p.mode = OutputMode::side_by_side;
  else
    throw std::invalid_argument("render: not an output mode: " + mode);
  p.no_face = NoFaceParams::from_config(cfg);
  p.mesh_step = static_cast<int>(cfg.integer("render.mesh_step", 1, 8));
  p.mouth_stretch = cfg.real("render.mouth_stretch", 1.0, 100.0);
  const auto colour = [&](const char* key) {
    const auto [r, g, b] = cfg.rgb(key);
    return cv::Vec3b(b, g, r);
  };
  const cv::Vec3b mouth = colour("render.mouth_colour");
  p.mouth_colour = {float(mouth[0]), float(mouth[1]), float(mouth[2])};
  p.background = colour("render.background");
  p.feather_px = cfg.real("render.feather_px", 0.0, 100.0);
  p.colour.mode = ColourMatchParams::mode_of(cfg.string("render.colour_match"));
  p.colour.sigma = cfg.real("render.colour_sigma", 0.01, 2.0);
  p.colour.ring = cfg.real("render.colour_ring", 0.0, 1.0);
  p.colour.smoothing = cfg.real("render.colour_smoothing", 0.0, 0.99);
  p.skin_rim = cfg.real("render.skin_rim", 0.0, 0.5);
  p.blend_levels = static_cast<int>(cfg.integer("render.blend_levels", 0, 6));
  return p;
}

RenderStage::RenderStage(const PersonaModel& puppet, const PersonaModel& driver,
                         const RenderParams& params)
    : puppet_(puppet),
      params_(params),
      to_driver_(puppet_to_driver(puppet, driver)),
      colour_([&] {
        ColourMatchParams c = params.colour;
        c.skin_map = params.skin_rim > 0;  // the rim's only reader
        return c;
      }()),
      blend_(params.blend_levels),
      held_(params.no_face) {}

namespace {

// The area of a triangle's projection onto the face's plane (model x and y): parting lips
// stretch the mouth's triangles along the face, and the depth the mesh takes on between them
// (the puppet's own mean surface there) must not count.
float triangle_area(const cv::Vec3f& a, const cv::Vec3f& b, const cv::Vec3f& c) {
  return 0.5f * std::abs((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]));
}

cv::Vec3f at(const cv::Mat3f& points, cv::Point2f uv) {
  return points(cvRound(uv.y), cvRound(uv.x));
}

}  // namespace

FrameFormat RenderStage::configure(const FrameFormat& input) {
  const CanonicalGrid& grid = puppet_.grid;
  mesh_ = grid_mesh(puppet_.mean_depth, puppet_.mask, grid, params_.mesh_step);
  base_ = grid_points(puppet_.mean_depth, grid);

  // The mouth region: the inner-lip polygon of the mean fiducials grown vertically by a
  // tenth of the mouth's width (the lips part along the vertical), and kept inside the
  // middle 80 % of the mouth's width: the corners stretch under any expression.
  const auto& f = puppet_.mean_fiducials;
  std::vector<cv::Point> lips;
  for (int i = 60; i <= 67; ++i) lips.emplace_back(cvRound(f[i].x), cvRound(f[i].y));
  cv::Mat1b mouth(base_.size(), 0);
  cv::fillPoly(mouth, std::vector<std::vector<cv::Point>>{lips}, 255);
  cv::polylines(mouth, std::vector<std::vector<cv::Point>>{lips}, true, 255);
  const float left = f[ibug::kMouthRight].x, right = f[ibug::kMouthLeft].x;
  const int grow = std::max(1, cvRound(0.1 * (right - left)));
  cv::dilate(mouth, mouth, cv::getStructuringElement(cv::MORPH_RECT, {1, 2 * grow + 1}));
  const int x0 = cvCeil(left + 0.1f * (right - left)), x1 = cvFloor(right - 0.1f * (right - left));
  mouth.colRange(0, std::clamp(x0, 0, mouth.cols)).setTo(0);
  mouth.colRange(std::clamp(x1 + 1, 0, mouth.cols), mouth.cols).setTo(0);
  uv_ = mesh_.grid_uv;
  triangles_ = mesh_.triangles;
  mouth_triangles_.clear();
  mouth_quads_.clear();
  mouth_area_.clear();
  stretch_.create(base_.rows / params_.mesh_step + 1, base_.cols / params_.mesh_step + 1);
  stretch_median_.create(stretch_.size());
  for (size_t t = 0; t < mesh_.triangles.size(); ++t) {
    const cv::Vec3i& tri = mesh_.triangles[t];
    bool inside = true;
    for (int k = 0; k < 3; ++k) {
      const cv::Point2f uv = mesh_.grid_uv[tri[k]];
      inside = inside && mouth(cvRound(uv.y), cvRound(uv.x));
    }
    if (!inside) continue;
    mouth_triangles_.push_back(static_cast<int>(t));
    const cv::Point2f a = mesh_.grid_uv[tri[0]], b = mesh_.grid_uv[tri[1]],
                      c = mesh_.grid_uv[tri[2]];
    mouth_quads_.emplace_back(cvRound(std::min({a.x, b.x, c.x})) / params_.mesh_step,
                              cvRound(std::min({a.y, b.y, c.y})) / params_.mesh_step);
    mouth_area_.push_back(triangle_area(at(base_, mesh_.grid_uv[tri[0]]),
                                        at(base_, mesh_.grid_uv[tri[1]]),
                                        at(base_, mesh_.grid_uv[tri[2]])));
  }

  colour_.reset();
  held_.configure(input.fps);
  FrameFormat out = input;
  if (params_.mode == OutputMode::side_by_side) out.width *= 2;
  return out;
}

void RenderStage::fill_texture(const FrameRecord& frame) {
  // The grid, then the interior's rows: the photos' mouth interior at its canvas's columns,
  // or two rows of the interior colour.
  const MouthPatch& patch = frame.mouth_interior;
  const bool photos = !patch.colour.empty();
  interior_ = photos ? patch.canvas : cv::Rect(0, 0, base_.cols, 2);
  texture_.create(base_.rows + interior_.height, base_.cols);
  const cv::Vec3f& m = params_.mouth_colour;
  texture_.rowRange(base_.rows, texture_.rows).setTo(cv::Vec4f(m[0], m[1], m[2], 0));
  for (int y = 0; y < base_.rows; ++y) {
    const cv::Vec3f* t = frame.texture[y];
    cv::Vec4f* padded = texture_[y];
    for (int x = 0; x < base_.cols; ++x) padded[x] = {t[x][0], t[x][1], t[x][2], 0};
  }
  if (!photos) return;
  assert(patch.colour.size() == interior_.size() && interior_.br().x <= base_.cols);
  for (int y = 0; y < interior_.height; ++y) {
    const cv::Vec3f* t = patch.colour[y];
    cv::Vec4f* padded = texture_[base_.rows + y] + interior_.x;
    for (int x = 0; x < interior_.width; ++x) padded[x] = {t[x][0], t[x][1], t[x][2], 0};
  }
}

void RenderStage::mark_stretched(std::vector<bool>& interior) {
  // Stretch of each mouth triangle, gathered per grid quad and median-filtered along the
  // rows: parting lips stretch a horizontal band of quads (maybe one quad tall), while a
  // lone stretched quad is noise in the deformation.
  stretch_.setTo(0);
  for (size_t j = 0; j < mouth_triangles_.size(); ++j) {
    const cv::Vec3i& tri = triangles_[mouth_triangles_[j]];
    const float area = triangle_area(cv::Vec3f(vertices_[tri[0]]), cv::Vec3f(vertices_[tri[1]]),
                                     cv::Vec3f(vertices_[tri[2]]));
    float& q = stretch_(mouth_quads_[j]);
    q = std::max(q, area / mouth_area_[j]);
  }
  stretch_median_.setTo(0);
  for (int y = 0; y < stretch_.rows; ++y)
    for (int x = 1; x + 1 < stretch_.cols; ++x) {
      const float a = stretch_(y, x - 1), b = stretch_(y, x), c = stretch_(y, x + 1);
      stretch_median_(y, x) = std::max(std::min(a, b), std::min(std::max(a, b), c));
    }
  for (size_t j = 0; j < mouth_triangles_.size(); ++j)
    interior[j] = stretch_median_(mouth_quads_[j]) > params_.mouth_stretch;
}

void RenderStage::mark_mouth_interior(const MouthPatch& patch) {
  // With the photos' interior, the triangles whose middle the deformation took inside the
  // lips' inner outline (60-67) it was made for, or within a mesh step of it: the edge then
  // runs over the lips, which the photos show too, not in a zigzag between teeth and lip.
  // Without, those stretched open.
  std::vector<bool> interior(mouth_triangles_.size());
  if (!patch.colour.empty()) {
    const std::vector<cv::Point2f> inner(patch.lips.begin() + 12, patch.lips.end());
    const double reach = params_.mesh_step;
    for (size_t j = 0; j < mouth_triangles_.size(); ++j) {
      const cv::Vec3i& tri = triangles_[mouth_triangles_[j]];
      const cv::Point3f middle = (vertices_[tri[0]] + vertices_[tri[1]] + vertices_[tri[2]]) / 3;
      interior[j] = cv::pointPolygonTest(inner, puppet_.grid.to_grid(middle), true) > -reach;
    }
  } else {
    mark_stretched(interior);
  }
  // Interior texels: the canvas on the grid where each corner went (half a texel inside, so
  // that bilinear lookups stay in the interior rows), or the interior colour's rows.
  const float top = static_cast<float>(base_.rows) + 0.5f;
  const float left = static_cast<float>(interior_.x) + 0.5f;
  const float right = static_cast<float>(interior_.br().x) - 1.5f;
  const float bottom = top + static_cast<float>(interior_.height) - 2;
  const auto interior_uv = [&](const cv::Point3f& p) {
    const cv::Point2f g = puppet_.grid.to_grid(p);
    return cv::Point2f(std::clamp(g.x, left, right),
                       std::clamp(top + g.y - static_cast<float>(interior_.y), top, bottom));
  };
  for (size_t j = 0; j < mouth_triangles_.size(); ++j) {
    if (!interior[j]) continue;
    // Same corners, texture looked up in the interior rows.
    cv::Vec3i& tri = triangles_[mouth_triangles_[j]];
    for (int k = 0; k < 3; ++k) {
      const cv::Point3f corner = vertices_[tri[k]];
      vertices_.push_back(corner);
      uv_.push_back(interior_uv(corner));
      tri[k] = static_cast<int>(vertices_.size()) - 1;
    }
  }
}

void RenderStage::draw(const FrameRecord& frame, cv::Mat3b& out) {
  const bool deform = !frame.puppet_displacement.empty();
  if (frame.texture.size() != base_.size() ||
      (!frame.texture_uv.empty() && frame.texture_uv.size() != base_.size()))
    throw std::runtime_error("render: the frame's texture is not the puppet's grid size");
  // The mesh's vertices, moved, and their texture coordinates; the last frame's interior
  // copies and triangles undone.
  const size_t n = mesh_.vertices.size();
  vertices_.resize(n);
  uv_.resize(n);
  for (const int t : mouth_triangles_) triangles_[t] = mesh_.triangles[t];
  const cv::Point2f last(static_cast<float>(base_.cols - 1), static_cast<float>(base_.rows - 1));
  for (size_t i = 0; i < n; ++i) {
    const cv::Point2f g = mesh_.grid_uv[i];
    cv::Vec3f v = at(base_, g);
    if (deform) v += at(frame.puppet_displacement, g);
    vertices_[i] = {v[0], v[1], v[2]};
    if (frame.texture_uv.empty()) {
      uv_[i] = g;
    } else {
      const cv::Vec2f t = frame.texture_uv(cvRound(g.y), cvRound(g.x));
      uv_[i] = {std::clamp(t[0], 0.f, last.x), std::clamp(t[1], 0.f, last.y)};
    }
  }
  fill_texture(frame);
  if (deform && frame.texture_uv.empty()) mark_mouth_interior(frame.mouth_interior);
  raster_.render(vertices_, triangles_, uv_, texture_, compose(to_driver_, *frame.pose),
                 frame.camera, out.size());

  const cv::Rect r = raster_.bounds() & cv::Rect(0, 0, out.cols, out.rows);
  if (r.empty()) return;
  const cv::Mat3f colour = raster_.colour()(r);
  const cv::Mat1f cov = raster_.coverage()(r);
  cv::Mat3b dst = out(r);
  if (params_.mode == OutputMode::face) {
    alpha_blend(colour, cov, dst);
    held_.keep(r, colour, cov);
    return;
  }
  // Colour match (src/render/colour_match.hpp): the face to the driver's skin and light.
  colour.copyTo(matched_);
  colour_.apply(out, r, cov, matched_);
  // Feathered edge: the coverage eroded and blurred, never beyond the coverage itself. The
  // erosion runs on the coverage in 16ths (exact, and 4x the lanes of float).
  const int f = cvRound(params_.feather_px);
  if (f > 0) {
    cov.convertTo(coverage16_, CV_8U, 16);
    cv::erode(coverage16_, coverage16_,
              cv::getStructuringElement(cv::MORPH_ELLIPSE, {f + 1, f + 1}));
    coverage16_.convertTo(soft_, CV_32F, 1 / 16.0);
    cv::GaussianBlur(soft_, soft_, {2 * f + 1, 2 * f + 1}, f / 2.0);
  }
  // The rim: over the driver's skin only (src/render/skin_rim.hpp).
  const bool rim = params_.skin_rim > 0;
  const cv::Mat1f* rim_keep = nullptr;
  if (rim)
    rim_keep = &rim_.keep(cov, colour_.driver_skin(),
                          std::max(1.f, static_cast<float>(params_.skin_rim * r.width)));
  alpha_.create(r.size());
  for (int y = 0; y < r.height; ++y) {
    const float* a_cov = cov[y];
    const float* a_soft = f > 0 ? soft_[y] : a_cov;
    float* a = alpha_[y];
    for (int x = 0; x < r.width; ++x)
      a[x] = std::max(0.f, std::min(a_soft[x], a_cov[x])) * (rim ? (*rim_keep)(y, x) : 1.f);
  }
  blend_.apply(matched_, alpha_, dst);
  // "hold" shows the face as blended (its bands carry this frame's coarse light near the rim)
  // over the frames that follow, by the same mask.
  if (held_.keeps()) {
    dst.convertTo(held_colour_, CV_32F);
    held_.keep(r, held_colour_, alpha_);
  }
}

void RenderStage::process(FrameRecord& frame) {
  const cv::Mat3b driver = frame.image;
  const bool face = frame.pose && !frame.texture.empty();
  cv::Mat3b panel;
  if (frame.new_track) colour_.reset();  // another shot's light: the colour match anew
  if (face) {
    panel = params_.mode == OutputMode::face ? cv::Mat3b(driver.size(), params_.background)
                                             : driver.clone();
    draw(frame, panel);
  } else {
    // A held face in `face` mode is shown on the mode's background.
    panel = params_.mode == OutputMode::face && held_.keeps()
                ? cv::Mat3b(driver.size(), params_.background)
                : driver.clone();
    held_.show(panel);
  }
  if (params_.mode != OutputMode::side_by_side) {
    frame.image = panel;
    return;
  }
  cv::Mat3b both(driver.rows, 2 * driver.cols);
  driver.copyTo(both.colRange(0, driver.cols));
  panel.copyTo(both.colRange(driver.cols, 2 * driver.cols));
  frame.image = both;
}

}  // namespace persona
