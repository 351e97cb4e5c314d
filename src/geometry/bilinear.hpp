// Bilinear lookup in an image of values (depths, maps, point grids), positions clamped to the
// image so a lookup at or beyond the border repeats the border.
#pragma once

#include <algorithm>
#include <type_traits>

#include <opencv2/core.hpp>

namespace persona {

/// Where a lookup at p reads in a row-major array of `size` with rows `stride` elements
/// apart: the top-left neighbour and the fractions. One tap serves several arrays on the
/// same grid (the per-pixel loops of the transfer read four at one position).
struct BilinearTap {
  int offset;  ///< element index of the top-left neighbour
  int stride;  ///< elements from one row to the next
  float fx, fy;
};

inline BilinearTap bilinear_tap(cv::Size size, int stride, cv::Point2f p) {
  const float x = std::clamp(p.x, 0.f, size.width - 1.001f);
  const float y = std::clamp(p.y, 0.f, size.height - 1.001f);
  const int x0 = static_cast<int>(x), y0 = static_cast<int>(y);
  return {y0 * stride + x0, stride, x - x0, y - y0};
}

template <class T>
T bilinear(const T* data, const BilinearTap& t) {
  const T* a = data + t.offset;
  const T* b = a + t.stride;
  return (1 - t.fy) * ((1 - t.fx) * a[0] + t.fx * a[1]) + t.fy * ((1 - t.fx) * b[0] + t.fx * b[1]);
}

/// The lookup for a plain struct of floats (several quantities packed at one grid position):
/// one weighted sum per float, which the compiler vectorises across the struct.
template <class T>
inline T bilinear_packed(const T* data, const BilinearTap& t) {
  static_assert(std::is_trivially_copyable_v<T> && sizeof(T) % sizeof(float) == 0);
  constexpr int N = sizeof(T) / sizeof(float);
  const float* a = reinterpret_cast<const float*>(data + t.offset);
  const float* b = reinterpret_cast<const float*>(data + t.offset + t.stride);
  const float w00 = (1 - t.fx) * (1 - t.fy), w01 = t.fx * (1 - t.fy);
  const float w10 = (1 - t.fx) * t.fy, w11 = t.fx * t.fy;
  T r;
  float* o = reinterpret_cast<float*>(&r);
  for (int n = 0; n < N; ++n) o[n] = w00 * a[n] + w01 * a[N + n] + w10 * b[n] + w11 * b[N + n];
  return r;
}

template <class T>
T bilinear(const cv::Mat_<T>& m, cv::Point2f p) {
  const int stride = static_cast<int>(m.step / sizeof(T));
  return bilinear(m[0], bilinear_tap(m.size(), stride, p));
}

}  // namespace persona
