#include "texture/lighting.hpp"

#include <cassert>
#include <cmath>

#include <Eigen/Dense>
#include <opencv2/imgproc.hpp>

namespace persona {

LightFitParams LightFitParams::from_config(const Config& cfg) {
  LightFitParams p;
  p.frontal_ratio = cfg.real("lighting.frontal_ratio", 0.0, 10.0);
  p.normal_sigma_px = cfg.real("lighting.normal_sigma_px", 0.0, 50.0);
  p.model_albedo = cfg.choice("lighting.albedo", {"uniform", "model"}) == "model";
  return p;
}

cv::Mat1f light_albedo(const PersonaModel& model, const LightFitParams& params) {
  if (params.model_albedo) return model.albedo;
  return cv::Mat1f(model.grid.size(), 1.f);
}

cv::Mat3f lighting_normals(const cv::Mat1f& depth, const CanonicalGrid& grid,
                           const LightFitParams& params) {
  if (params.normal_sigma_px <= 0) return shape_normals(depth, grid);
  cv::Mat1f smooth;
  cv::GaussianBlur(depth, smooth, {0, 0}, params.normal_sigma_px);
  return shape_normals(smooth, grid);
}

std::optional<Illumination> estimate_light(const cv::Mat1f& gray, const cv::Mat1b& mask,
                                           const cv::Mat1f& albedo, const cv::Mat3f& normals,
                                           const LightFitParams& params) {
  assert(gray.size() == mask.size() && gray.size() == albedo.size() &&
         gray.size() == normals.size() && params.step >= 1);
  const double kappa = params.frontal_ratio;
  Eigen::Matrix3d ata = Eigen::Matrix3d::Zero();
  Eigen::Vector3d atb = Eigen::Vector3d::Zero();
  int used = 0;
  for (int y = 0; y < gray.rows; y += params.step)
    for (int x = 0; x < gray.cols; x += params.step) {
      const float g = gray(y, x), rho = albedo(y, x);
      if (!mask(y, x) || !(rho > 0) || g < params.min_intensity || g > params.max_intensity)
        continue;
      const cv::Vec3f& n = normals(y, x);
      const Eigen::Vector3d a(rho * (1 + kappa * n[2]), rho * n[0], rho * n[1]);
      ata.selfadjointView<Eigen::Lower>().rankUpdate(a);
      atb += a * g;
      ++used;
    }
  if (used < params.min_pixels) return std::nullopt;
  const Eigen::Matrix3d full = ata.selfadjointView<Eigen::Lower>();
  // A face seen flat (all normals alike) cannot tell where the light comes from.
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(full, Eigen::EigenvaluesOnly);
  if (!(eig.eigenvalues()(0) > 1e-6 * eig.eigenvalues()(2))) return std::nullopt;
  const Eigen::Vector3d l = full.ldlt().solve(atb);
  return Illumination(static_cast<float>(l(0)), static_cast<float>(l(1)), static_cast<float>(l(2)),
                      static_cast<float>(kappa * l(0)));
}

cv::Mat1f luma(const cv::Mat& bgr) {
  assert(bgr.channels() == 3);
  cv::Mat f = bgr;
  if (bgr.depth() != CV_32F) bgr.convertTo(f, CV_32F);
  cv::Mat1f y;
  cv::transform(f, y, cv::Matx13f(0.114f, 0.587f, 0.299f));
  return y;
}

double light_similarity(const Illumination& a, const Illumination& b, double sigma) {
  assert(sigma > 0);
  const double na = cv::norm(a), nb = cv::norm(b);
  if (!(na > 0) || !(nb > 0)) return 0;
  const double d2 = cv::norm(cv::Vec4d(a) / na - cv::Vec4d(b) / nb, cv::NORM_L2SQR);
  return std::exp(-d2 / (2 * sigma * sigma));
}

void shading(const cv::Mat3f& normals, const Illumination& light, cv::Mat1f& out) {
  cv::transform(normals, out, cv::Matx<float, 1, 4>(light[1], light[2], light[3], light[0]));
}

void surface_normals(const cv::Mat3f& points, cv::Mat3f& normals) {
  normals.create(points.size());
  const int w = points.cols, h = points.rows;
  for (int y = 0; y < h; ++y) {
    const cv::Vec3f* up = points[std::max(y - 1, 0)];
    const cv::Vec3f* down = points[std::min(y + 1, h - 1)];
    const cv::Vec3f* row = points[y];
    cv::Vec3f* n = normals[y];
    for (int x = 0; x < w; ++x) {
      const cv::Vec3f du = row[std::min(x + 1, w - 1)] - row[std::max(x - 1, 0)];
      const cv::Vec3f dv = down[x] - up[x];
      // Columns run along +x and rows along -y: dv x du points towards the viewer.
      const cv::Vec3f c = dv.cross(du);
      const float len = std::sqrt(c.dot(c));
      n[x] = len > 0 ? c / len : cv::Vec3f(0, 0, 1);
    }
  }
}

}  // namespace persona
