#include "render/rasterizer.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <stdexcept>
#include <type_traits>

#include <opencv2/core/utility.hpp>
#include <opencv2/imgproc.hpp>

namespace persona {

namespace {

// The coverage pass revisits only the triangles binned to tiles holding edge pixels.
constexpr int kTile = 8;

// Horizontal bands of whole tile rows, one task each. Every band walks all triangles, so a
// single thread gets a single band; more threads get two bands each, for balance.
template <class Body>
void for_each_band(cv::Rect bounds, Body&& body) {
  if (bounds.empty()) return;
  const int tile_rows = (bounds.height + kTile - 1) / kTile;
  const int threads = cv::getNumThreads();
  const int bands = std::min(tile_rows, threads > 1 ? 2 * threads : 1);
  cv::parallel_for_(
      cv::Range(0, bands),
      [&](const cv::Range& r) {
        for (int b = r.start; b < r.end; ++b) {
          const int y0 = bounds.y + kTile * (tile_rows * b / bands);
          const int y1 = std::min(bounds.br().y, bounds.y + kTile * (tile_rows * (b + 1) / bands));
          body(cv::Rect(bounds.x, y0, bounds.width, y1 - y0));
        }
      },
      bands);
}

// An image's pixels as a pointer and row step, copied into the drawing loop's locals (a
// cv::Mat's fields would be reloaded after every store through the image).
template <class T>
struct Pixels {
  explicit Pixels(const cv::Mat& m) : data(m.data), step(m.step[0]), cols(m.cols), rows(m.rows) {}
  T* row(int y) const { return reinterpret_cast<T*>(data + step * y); }
  T& operator()(int y, int x) const { return row(y)[x]; }
  uchar* data;
  size_t step;
  int cols, rows;
};

// The top-left of the 2 x 2 texels around (u, v), clamped to the image, and the weights.
template <class T>
void taps(const Pixels<T>& image, float& u, float& v, int& x, int& y) {
  u = std::clamp(u, 0.f, static_cast<float>(image.cols - 1));
  v = std::clamp(v, 0.f, static_cast<float>(image.rows - 1));
  x = std::min(static_cast<int>(u), image.cols - 2);
  y = std::min(static_cast<int>(v), image.rows - 2);
  u -= x, v -= y;
}

template <class T>
cv::Vec3f bilinear(const Pixels<const T>& image, float u, float v) {
  int x, y;
  taps(image, u, v, x, y);
  const float fx = u, fy = v;
  const T* r0 = image.row(y) + x;
  const T* r1 = image.row(y + 1) + x;
  const cv::Vec3f top = cv::Vec3f(r0[0]) * (1 - fx) + cv::Vec3f(r0[1]) * fx;
  const cv::Vec3f bottom = cv::Vec3f(r1[0]) * (1 - fx) + cv::Vec3f(r1[1]) * fx;
  return top * (1 - fy) + bottom * fy;
}

// A padded float texel as one 4-lane vector (the GCC/Clang vector extension: SSE on
// baseline x86-64), so each of the four taps is one load; per lane the same operations, in
// the same order, as the 3-channel lookup above.
using Lanes = float __attribute__((vector_size(16)));

cv::Vec3f bilinear(const Pixels<const cv::Vec4f>& image, float u, float v) {
  int x, y;
  taps(image, u, v, x, y);
  const float fx = u, fy = v;
  const auto tap = [](const cv::Vec4f& p) {
    Lanes l;
    std::memcpy(&l, p.val, sizeof l);
    return l;
  };
  const cv::Vec4f* r0 = image.row(y) + x;
  const cv::Vec4f* r1 = image.row(y + 1) + x;
  const Lanes top = tap(r0[0]) * (1 - fx) + tap(r0[1]) * fx;
  const Lanes bottom = tap(r1[0]) * (1 - fx) + tap(r1[1]) * fx;
  const Lanes m = top * (1 - fy) + bottom * fy;
  return {m[0], m[1], m[2]};
}

}  // namespace

void Rasterizer::begin(const std::vector<cv::Point3f>& vertices,
                       const std::vector<cv::Vec3i>& triangles, const Pose& pose,
                       const Camera& camera, cv::Size size, int type,
                       const RasterOptions& options) {
  if (size.width <= 0 || size.height <= 0) throw std::invalid_argument("render: empty target size");
  const int n = static_cast<int>(vertices.size());
  for (const auto& t : triangles)
    if (std::min({t[0], t[1], t[2]}) < 0 || std::max({t[0], t[1], t[2]}) >= n)
      throw std::invalid_argument("render: triangle vertex index out of range");
  if (!(options.near > 0)) throw std::invalid_argument("render: near plane must be positive");
  options_ = options;

  // Only the previous frame's bounds can be dirty.
  if (colour_.size() != size || colour_.type() != type) {
    colour_ = cv::Mat::zeros(size, type);
    coverage_ = cv::Mat1f::zeros(size);
    inv_depth_ = cv::Mat1f::zeros(size);
    samples_ = cv::Mat_<std::uint16_t>::zeros(size);
    hit_.create(size), edge_.create(size), dilated_.create(size);
  } else if (!bounds_.empty()) {
    // Row by row (all-zero bytes are 0.f): cheaper than setTo's general fill.
    for (cv::Mat* m :
         {&colour_, static_cast<cv::Mat*>(&coverage_), static_cast<cv::Mat*>(&inv_depth_)})
      for (int y = bounds_.y; y < bounds_.br().y; ++y)
        std::memset(m->ptr(y, bounds_.x), 0, bounds_.width * m->elemSize());
  }

  projected_.resize(vertices.size());
  const cv::Matx33f R = pose.R;
  const cv::Vec3f t = pose.t;
  const float f = static_cast<float>(camera.focal), near = static_cast<float>(options.near);
  const cv::Point2f c = camera.centre;
  cv::parallel_for_(cv::Range(0, n), [&](const cv::Range& r) {
    for (int i = r.start; i < r.end; ++i) {
      const cv::Vec3f X = R * cv::Vec3f(vertices[i].x, vertices[i].y, vertices[i].z) + t;
      Projected& p = projected_[i];
      p.inv_z = 0;
      if (!(X[2] >= near)) continue;
      const float iz = 1 / X[2];
      const cv::Point2f s(c.x + f * X[0] * iz, c.y + f * X[1] * iz);
      if (!in_guard_band(s)) continue;
      p = {snap(s), iz};
    }
  });

  // Every pixel a triangle or its sub-samples can reach, plus the one-pixel ring the
  // coverage pass looks at.
  int x0 = INT32_MAX, y0 = INT32_MAX, x1 = INT32_MIN, y1 = INT32_MIN;
  for (const auto& p : projected_)
    if (p.inv_z > 0)
      x0 = std::min(x0, p.p.x), x1 = std::max(x1, p.p.x), y0 = std::min(y0, p.p.y),
      y1 = std::max(y1, p.p.y);
  bounds_ = x0 > x1 ? cv::Rect()
                    : cv::Rect(cv::Point((x0 >> 8) - 1, (y0 >> 8) - 1),
                               cv::Point((x1 >> 8) + 3, (y1 >> 8) + 3)) &
                          cv::Rect(cv::Point(), size);
}

cv::Rect Rasterizer::bounds_of(const cv::Vec3i& t, cv::Rect band, int margin) const {
  const Projected &a = projected_[t[0]], &b = projected_[t[1]], &c = projected_[t[2]];
  if (a.inv_z == 0 || b.inv_z == 0 || c.inv_z == 0) return {};
  return pixel_bounds(a.p, b.p, c.p, band, margin);
}

inline bool Rasterizer::setup(const cv::Vec3i& t, ScreenTriangle& tri) const {
  if (!tri.set(projected_[t[0]].p, projected_[t[1]].p, projected_[t[2]].p)) return false;
  // The model's counter-clockwise (seen from +z) turns negative in y-down pixels.
  return !options_.cull_back_faces || tri.signed_area() < 0;
}

template <class Pixel, class Shade>
void Rasterizer::draw(const std::vector<cv::Vec3i>& triangles, Shade&& shade) {
  tiles_ = {(bounds_.width + kTile - 1) / kTile, (bounds_.height + kTile - 1) / kTile};
  const size_t tiles = static_cast<size_t>(tiles_.area());
  if (bins_.size() < tiles) bins_.resize(tiles);
  for (size_t i = 0; i < tiles; ++i) bins_[i].clear();
  for_each_band(bounds_, [&](cv::Rect band) {
    ScreenTriangle tri;
    const Pixels<float> depth(inv_depth_);
    const Pixels<Pixel> colour(colour_);
    for (size_t i = 0; i < triangles.size(); ++i) {
      const cv::Vec3i& t = triangles[i];
      // Binned by its reach including sub-samples (if it can cover anything): the bands own
      // disjoint tile rows.
      const cv::Rect reach = bounds_of(t, band, ScreenTriangle::kSampleReach);
      if (reach.empty() || !setup(t, tri)) continue;
      const cv::Point t0 = (reach.tl() - bounds_.tl()) / kTile;
      const cv::Point t1 = (reach.br() - cv::Point(1, 1) - bounds_.tl()) / kTile;
      for (int ty = t0.y; ty <= t1.y; ++ty)
        for (int tx = t0.x; tx <= t1.x; ++tx)
          bins_[ty * tiles_.width + tx].push_back(static_cast<int>(i));
      const cv::Rect r = bounds_of(t, band, 0);
      if (r.empty()) continue;
      const float z0 = projected_[t[0]].inv_z, z1 = projected_[t[1]].inv_z,
                  z2 = projected_[t[2]].inv_z;
      const auto texel = shade(t);
      tri.for_each_pixel(r, [&](int x, int y, float w0, float w1, float w2) {
        const float iz = w0 * z0 + w1 * z1 + w2 * z2;
        float& d = depth(y, x);
        if (iz <= d) return;
        d = iz;
        // Attributes are linear in screen space only after division by z.
        const float s = 1 / iz;
        colour(y, x) = texel(w0 * z0 * s, w1 * z1 * s, w2 * z2 * s);
      });
    }
  });
  resolve_coverage<Pixel>(triangles);
}

template <class Pixel>
void Rasterizer::resolve_coverage(const std::vector<cv::Vec3i>& triangles) {
  if (bounds_.empty()) return;
  cv::Mat1b hit = hit_(bounds_), edge = edge_(bounds_), dilated = dilated_(bounds_);
  cv::Mat1f coverage = coverage_(bounds_);
  cv::compare(inv_depth_(bounds_), 0, hit, cv::CMP_GT);
  hit.convertTo(coverage, CV_32F, 1 / 255.0);
  // Partly covered pixels can only be where the centre-sampled mask changes.
  constexpr int kIsolated = cv::BORDER_CONSTANT | cv::BORDER_ISOLATED;
  cv::dilate(hit, dilated, cv::Mat(), {-1, -1}, 1, kIsolated);
  cv::erode(hit, edge, cv::Mat(), {-1, -1}, 1, kIsolated);
  cv::compare(dilated, edge, edge, cv::CMP_NE);

  // The edge pixels, listed row by row, and the tiles holding any: the mask read eight
  // pixels at a time (the edge is a thin curve through mostly empty rows).
  edge_pixels_.clear();
  edge_tiles_.assign(tiles_.area(), 0);
  for (int y = bounds_.y; y < bounds_.br().y; ++y) {
    const uchar* e = edge_[y];
    for (int x = bounds_.x; x < bounds_.br().x;) {
      std::uint64_t eight = 0;
      if (x + 8 <= bounds_.br().x) std::memcpy(&eight, e + x, 8);
      if (x + 8 <= bounds_.br().x && eight == 0) {
        x += 8;
        continue;
      }
      const int end = std::min(x + 8, bounds_.br().x);
      for (; x < end; ++x)
        if (e[x]) {
          edge_pixels_.emplace_back(x, y);
          edge_tiles_[(y - bounds_.y) / kTile * tiles_.width + (x - bounds_.x) / kTile] = 1;
        }
    }
  }
  const auto any_edge = [&](cv::Rect r) {
    for (int y = r.y; y < r.br().y; ++y)
      for (int x = r.x; x < r.br().x; ++x)
        if (edge_(y, x)) return true;
    return false;
  };
  for_each_band(bounds_, [&](cv::Rect band) {
    ScreenTriangle tri;
    for (int ty = (band.y - bounds_.y) / kTile; ty * kTile < band.br().y - bounds_.y; ++ty)
      for (int tx = 0; tx < tiles_.width; ++tx) {
        if (!edge_tiles_[ty * tiles_.width + tx]) continue;
        const cv::Rect tile =
            cv::Rect(bounds_.x + tx * kTile, bounds_.y + ty * kTile, kTile, kTile) & bounds_;
        // Sub-pixel triangles covering no centre count here too.
        for (const int i : bins_[ty * tiles_.width + tx]) {
          const cv::Vec3i& t = triangles[i];
          const cv::Rect r = bounds_of(t, tile, ScreenTriangle::kSampleReach);
          if (!any_edge(r) || !setup(t, tri)) continue;
          const SampleMasks mask(tri);
          for (int y = r.y; y < r.br().y; ++y)
            for (int x = r.x; x < r.br().x; ++x)
              if (edge_(y, x)) samples_(y, x) |= mask(x, y);
        }
      }
  });

  // Only centre-less pixels are written, only centre-covered ones read: any order will do.
  const cv::Rect image(cv::Point(), colour_.size());
  for (const cv::Point& p : edge_pixels_) {
    const int x = p.x, y = p.y;
    const int n = std::popcount(samples_(y, x));
    samples_(y, x) = 0;
    coverage_(y, x) = n / 16.f;
    if (hit_(y, x) || n == 0) continue;
    cv::Vec3f sum = 0;
    int count = 0;
    for (int dy = -1; dy <= 1; ++dy)
      for (int dx = -1; dx <= 1; ++dx)
        if (image.contains({x + dx, y + dy}) && hit_(y + dy, x + dx))
          sum += cv::Vec3f(colour_.at<Pixel>(y + dy, x + dx)), ++count;
    if (count) colour_.at<Pixel>(y, x) = Pixel(sum / count);
  }
}

void Rasterizer::render(const std::vector<cv::Point3f>& vertices,
                        const std::vector<cv::Vec3i>& triangles, const std::vector<cv::Point2f>& uv,
                        const cv::Mat& texture, const Pose& pose, const Camera& camera,
                        cv::Size size, const RasterOptions& options) {
  if (uv.size() != vertices.size())
    throw std::invalid_argument("render: one texture coordinate per vertex needed");
  if (texture.type() != CV_8UC3 && texture.type() != CV_32FC3 && texture.type() != CV_32FC4)
    throw std::invalid_argument("render: texture must be CV_8UC3, CV_32FC3 or CV_32FC4");
  if (texture.cols < 2 || texture.rows < 2)
    throw std::invalid_argument("render: texture smaller than 2x2");
  begin(vertices, triangles, pose, camera, size, texture.depth() == CV_8U ? CV_8UC3 : CV_32FC3,
        options);
  const auto textured = [&]<class T>(const cv::Mat_<T>& tex) {
    using Pixel = std::conditional_t<std::is_same_v<T, cv::Vec3b>, cv::Vec3b, cv::Vec3f>;
    const Pixels<const T> texels(tex);
    draw<Pixel>(triangles, [&](const cv::Vec3i& t) {
      return [&texels, a = uv[t[0]], b = uv[t[1]], c = uv[t[2]]](float b0, float b1, float b2) {
        const cv::Point2f p = b0 * a + b1 * b + b2 * c;
        return Pixel(bilinear(texels, p.x, p.y));
      };
    });
  };
  if (texture.type() == CV_8UC3)
    textured(cv::Mat3b(texture));
  else if (texture.type() == CV_32FC3)
    textured(cv::Mat3f(texture));
  else
    textured(cv::Mat4f(texture));
}

void Rasterizer::render_shaded(const std::vector<cv::Point3f>& vertices,
                               const std::vector<cv::Vec3i>& triangles,
                               const std::vector<cv::Point3f>& normals, const Light& light,
                               const Pose& pose, const Camera& camera, cv::Size size,
                               const RasterOptions& options) {
  if (normals.size() != vertices.size())
    throw std::invalid_argument("render: one normal per vertex needed");
  begin(vertices, triangles, pose, camera, size, CV_8UC3, options);
  normals_.resize(normals.size());
  const cv::Matx33f R = pose.R;
  for (size_t i = 0; i < normals.size(); ++i)
    normals_[i] = R * cv::Vec3f(normals[i].x, normals[i].y, normals[i].z);
  draw<cv::Vec3b>(triangles, [&](const cv::Vec3i& t) {
    return [&light, a = normals_[t[0]], b = normals_[t[1]], c = normals_[t[2]]](float b0, float b1,
                                                                                float b2) {
      const cv::Vec3f n = b0 * a + b1 * b + b2 * c;
      const float lambert =
          std::max(0.f, n.dot(light.towards_light)) / std::max(1e-6f, std::sqrt(n.dot(n)));
      return cv::Vec3b(light.albedo * (light.ambient + light.diffuse * lambert));
    };
  });
}

}  // namespace persona
