#include "texture/relight.hpp"

#include <algorithm>
#include <cassert>
#include <stdexcept>

#include <opencv2/imgproc.hpp>

namespace persona {

RelightParams RelightParams::from_config(const Config& cfg) {
  RelightParams p;
  p.strength = cfg.real("relight.strength", 0.0, 1.0);
  p.max_ratio = cfg.real("relight.max_ratio", 1.0, 10.0);
  p.smoothing = cfg.real("relight.smoothing", 0.0, 0.99);
  p.fit = LightFitParams::from_config(cfg);
  return p;
}

namespace {

// Gaussian width (halved grid px) over which the face's ratio is carried beyond its edge.
constexpr double kSpreadSigma = 3;

// The mean of `a` over the mask's pixels.
double masked_mean(const cv::Mat1f& a, const cv::Mat1b& mask) {
  return cv::mean(a, mask)[0];
}

}  // namespace

Relighting::Relighting(const PersonaModel& puppet, const RelightParams& params)
    : puppet_(puppet), params_(params) {
  if (params.strength < 0 || params.strength > 1 || params.max_ratio < 1 || params.smoothing < 0 ||
      params.smoothing >= 1 || params.fit.normal_sigma_px < 0 || params.fit.step < 1)
    throw std::invalid_argument("relight: parameters out of range");
  const cv::Size grid = puppet.grid.size();
  const cv::Mat1f albedo = light_albedo(puppet, params.fit);
  if (albedo.size() != grid || puppet.mean_depth.size() != grid || puppet.mask.size() != grid)
    throw std::runtime_error("relight: the model lacks an albedo, mean shape or mask of its grid");
  // Everything is computed on the grid halved, in the same sense as at full size.
  coarse_ = {(grid.width + 1) / 2, (grid.height + 1) / 2};
  fit_ = params.fit;
  fit_.step = std::max(1, params.fit.step / 2);
  fit_.normal_sigma_px = params.fit.normal_sigma_px / 2;
  halve(grid_points(puppet.mean_depth, puppet.grid), points_);
  smooth_surface(points_, normals_);
  halve(albedo, albedo_);
  cv::Mat1f mask;
  puppet.mask.convertTo(mask, CV_32F, 1.0 / 255);
  cv::Mat1f inside;
  halve(mask, inside);
  mask_ = inside >= 0.5f;
  mask_.convertTo(inside, CV_32F, 1.0 / 255);
  cv::GaussianBlur(inside, spread_, {0, 0}, kSpreadSigma);
}

void Relighting::halve(const cv::Mat& full, cv::Mat& half) const {
  cv::resize(full, half, coarse_, 0, 0, cv::INTER_AREA);
}

void Relighting::smooth_surface(const cv::Mat3f& points, cv::Mat3f& normals) {
  // The points' x and y are linear on the grid, which the blur keeps away from its border.
  if (fit_.normal_sigma_px <= 0) return surface_normals(points, normals);
  cv::GaussianBlur(points, smoothed_points_, {0, 0}, fit_.normal_sigma_px);
  surface_normals(smoothed_points_, normals);
}

void Relighting::apply(const cv::Mat3f& texture, const cv::Mat2f& texture_uv,
                       const Illumination& driver_light, const cv::Mat3f& displacement,
                       cv::Mat3f& out) {
  const cv::Size grid = puppet_.grid.size();
  assert(texture.size() == grid && (texture_uv.empty() || texture_uv.size() == grid) &&
         (displacement.empty() || displacement.size() == grid));
  const auto unchanged = [&] {
    texture.copyTo(out);
    ratio_ = cv::Mat1f(grid, 1.f);
  };
  const double n = cv::norm(driver_light);
  if (!(n > 0)) return unchanged();  // no direction to go by
  const Illumination unit = driver_light * static_cast<float>(1 / n);
  smoothed_ = smoothed_ ? *smoothed_ * static_cast<float>(params_.smoothing) +
                              unit * static_cast<float>(1 - params_.smoothing)
                        : unit;

  // The texture's own light, fitted where it shows each mean-grid point.
  cv::Mat1f gray = luma(texture);
  if (!texture_uv.empty()) {
    cv::remap(gray, warped_, texture_uv, cv::noArray(), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
    gray = warped_;
  }
  halve(gray, gray_);
  texture_light_ = estimate_light(gray_, mask_, albedo_, normals_, fit_);
  if (texture_light_) shading(normals_, *texture_light_, own_);
  const double own_mean = texture_light_ ? masked_mean(own_, mask_) : 0;
  shading(normals_, *smoothed_, lit_);
  const double lit_mean = masked_mean(lit_, mask_);
  if (!(own_mean > 0) || !(lit_mean > 0)) return unchanged();  // a light leaving it dark

  if (!displacement.empty()) {
    halve(displacement, deformed_);
    deformed_ += points_;
    smooth_surface(deformed_, deformed_normals_);
    shading(deformed_normals_, *smoothed_, lit_);
  }
  // Both shadings kept off zero (the first-order light does not clamp attached shadows),
  // the driver's scaled to the texture's mean on the mean mesh.
  const float k = static_cast<float>(own_mean / lit_mean);
  const float floor_own = static_cast<float>(0.05 * own_mean);
  const float lo = static_cast<float>(1 / params_.max_ratio);
  const float hi = static_cast<float>(params_.max_ratio);
  const float strength = static_cast<float>(params_.strength);
  coarse_ratio_.create(coarse_);
  for (int y = 0; y < coarse_.height; ++y)
    for (int x = 0; x < coarse_.width; ++x) {
      const float r =
          std::clamp(std::max(k * lit_(y, x), floor_own) / std::max(own_(y, x), floor_own), lo, hi);
      coarse_ratio_(y, x) = mask_(y, x) ? 1 + strength * (r - 1) : 0.f;
    }
  // Beyond the face, where the shape is only extended, the ratio of the face nearby, so that
  // the texture the render reads at the mesh's edge has no step.
  cv::GaussianBlur(coarse_ratio_, spread_ratio_, {0, 0}, kSpreadSigma);
  for (int y = 0; y < coarse_.height; ++y)
    for (int x = 0; x < coarse_.width; ++x)
      if (!mask_(y, x))
        coarse_ratio_(y, x) = spread_(y, x) > 1e-3f ? spread_ratio_(y, x) / spread_(y, x) : 1.f;
  cv::resize(coarse_ratio_, ratio_, grid, 0, 0, cv::INTER_LINEAR);
  // On the texture's own grid: the ratio at the mean-grid point each texel shows, the
  // texture coordinates' inverse taken to first order (they move smoothly and little).
  if (!texture_uv.empty()) {
    inverse_uv_.create(grid);
    for (int y = 0; y < grid.height; ++y)
      for (int x = 0; x < grid.width; ++x)
        inverse_uv_(y, x) = cv::Vec2f(2.f * x, 2.f * y) - texture_uv(y, x);
    cv::remap(ratio_, warped_, inverse_uv_, cv::noArray(), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
    std::swap(ratio_, warped_);
  }
  out.create(grid);
  for (int y = 0; y < grid.height; ++y) {
    const cv::Vec3f* t = texture[y];
    const float* r = ratio_[y];
    cv::Vec3f* o = out[y];
    for (int x = 0; x < grid.width; ++x) o[x] = t[x] * r[x];
  }
}

}  // namespace persona
