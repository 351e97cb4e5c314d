#include "render/multiband_blend.hpp"

#include <algorithm>

#include <opencv2/imgproc.hpp>

namespace persona {

void alpha_blend(const cv::Mat3f& layer, const cv::Mat1f& mask, cv::Mat3b& image) {
  for (int y = 0; y < image.rows; ++y) {
    const float* a = mask[y];
    const cv::Vec3f* c = layer[y];
    cv::Vec3b* o = image[y];
    for (int x = 0; x < image.cols; ++x) {
      if (a[x] <= 0) continue;
      for (int k = 0; k < 3; ++k)
        o[x][k] = cv::saturate_cast<uchar>(a[x] * c[x][k] + (1 - a[x]) * o[x][k]);
    }
  }
}

void MultibandBlend::apply(const cv::Mat3f& layer, const cv::Mat1f& mask, cv::Mat3b& image) {
  CV_Assert(layer.size() == image.size() && mask.size() == image.size());
  // No level smaller than a few pixels: its erosion would leave nothing.
  int levels = levels_;
  while (levels > 0 && (std::min(image.rows, image.cols) >> levels) < 8) --levels;
  if (levels == 0) return alpha_blend(layer, mask, image);

  // The pyramid is linear: blending the layer's bands with the image's is adding the bands of
  // their difference, each weighted by its level's mask. Beyond the mask the difference is
  // taken as zero (the layer there is the image).
  bands_.resize(levels + 1);
  masks_.resize(levels + 1);
  cv::Mat3f& difference = bands_[0];
  difference.create(image.size());
  for (int y = 0; y < image.rows; ++y) {
    const float* a = mask[y];
    const cv::Vec3f* c = layer[y];
    const cv::Vec3b* o = image[y];
    cv::Vec3f* d = difference[y];
    for (int x = 0; x < image.cols; ++x)
      d[x] = a[x] > 0 ? c[x] - cv::Vec3f(o[x][0], o[x][1], o[x][2]) : cv::Vec3f();
  }
  masks_[0] = mask;
  // pyrDown's kernel reaches 2 pixels of its finer level, pyrUp's 1 of its coarser. Eroding
  // each level's mask by a pixel of its own keeps the collapsed bands inside the mask but for
  // the kernels' faint tails (under a gray level, measured); eroding by the kernels' whole
  // reach would keep the coarse bands twice as far from the edge.
  static const cv::Mat erosion = cv::getStructuringElement(cv::MORPH_RECT, {3, 3});
  for (int l = 1; l <= levels; ++l) {
    cv::pyrDown(bands_[l - 1], bands_[l]);
    cv::pyrDown(masks_[l - 1], masks_[l]);
    cv::erode(masks_[l], masks_[l], erosion);
  }
  // Collapse, coarsest first: sum_l = up(sum_l+1) + mask_l * (G_l - up(G_l+1)).
  sums_.resize(levels + 1);
  expanded_.resize(levels);
  const cv::Mat3f& top = bands_[levels];
  sums_[levels].create(top.size());
  for (int y = 0; y < top.rows; ++y)
    for (int x = 0; x < top.cols; ++x) sums_[levels](y, x) = top(y, x) * masks_[levels](y, x);
  for (int l = levels - 1; l >= 0; --l) {
    const cv::Mat3f& g = bands_[l];
    cv::pyrUp(bands_[l + 1], expanded_[l], g.size());
    cv::pyrUp(sums_[l + 1], sums_[l], g.size());
    for (int y = 0; y < g.rows; ++y) {
      const cv::Vec3f* gy = g[y];
      const cv::Vec3f* e = expanded_[l][y];
      const float* a = masks_[l][y];
      cv::Vec3f* s = sums_[l][y];
      for (int x = 0; x < g.cols; ++x) s[x] += a[x] * (gy[x] - e[x]);
    }
  }
  for (int y = 0; y < image.rows; ++y) {
    const cv::Vec3f* s = sums_[0][y];
    cv::Vec3b* o = image[y];
    for (int x = 0; x < image.cols; ++x)
      for (int k = 0; k < 3; ++k) o[x][k] = cv::saturate_cast<uchar>(o[x][k] + s[x][k]);
  }
}

}  // namespace persona
