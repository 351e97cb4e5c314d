// The iBUG-68 landmark scheme and the paper's 49 inner fiducials.
#pragma once

#include <array>
#include <cmath>
#include <vector>

namespace persona {

inline constexpr int kLandmarks = 68;
inline constexpr int kFiducials = 49;

/// The 49 fiducials (paper §4; IntraFace's inner set): iBUG-68 minus the 17 jaw points
/// (view-dependent silhouette) and the inner mouth corners 60 and 64.
inline constexpr std::array<int, kFiducials> kFiducialIndices = [] {
  std::array<int, kFiducials> a{};
  int n = 0;
  for (int i = 17; i < kLandmarks; ++i)
    if (i != 60 && i != 64) a[n++] = i;
  return a;
}();

/// The 49 fiducials of 68 landmarks (any point type), in kFiducialIndices order.
template <class Point>
std::vector<Point> fiducials49(const std::vector<Point>& landmarks68) {
  std::vector<Point> out;
  for (int i : kFiducialIndices) out.push_back(landmarks68[i]);
  return out;
}

/// Named iBUG indices used for geometry.
namespace ibug {
inline constexpr int kRightEyeOuter = 36;  // subject's right, image left
inline constexpr int kLeftEyeOuter = 45;
inline constexpr int kNoseTip = 30;
inline constexpr int kMouthRight = 48;
inline constexpr int kMouthLeft = 54;
}  // namespace ibug

/// The distance between the outer eye corners: the unit in which faces of any size compare.
template <class Point>
double inter_ocular(const std::vector<Point>& landmarks68) {
  const auto d = landmarks68[ibug::kLeftEyeOuter] - landmarks68[ibug::kRightEyeOuter];
  return std::hypot(double(d.x), double(d.y));
}

/// The inner lips' gap: the mean of 61-67, 62-66 and 63-65, in the landmarks' units.
template <class Point>
double inner_lip_gap(const std::vector<Point>& landmarks68) {
  const auto gap = [&](int a, int b) {
    const auto d = landmarks68[a] - landmarks68[b];
    return std::hypot(double(d.x), double(d.y));
  };
  return (gap(61, 67) + gap(62, 66) + gap(63, 65)) / 3;
}

}  // namespace persona
