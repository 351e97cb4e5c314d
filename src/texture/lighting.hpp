// The light on a face, in the canonical frame every model shares (paper §7's relighting).
// A Lambertian face of albedo rho and unit normal n appears as rho (l0 + l1 nx + l2 ny + l3 nz)
// under a first-order spherical-harmonic light l: an ambient term and one direction, the
// rank-4 model photometric stereo resolves each collection into. Every model's albedo and
// normals live on the same grid, so a photo of one model and a frame of another have
// lights that can be compared.
//
// Two things a face cannot tell apart are fixed by the fit rather than left to noise. The
// ambient term and the frontal part of the light look alike on a face whose normals are
// mostly frontal, so a model's albedo errors would decide their split (fits on real
// drivers gave lights from behind the head): the frontal part is tied to the ambient by
// `frontal_ratio`, and what is fitted is the light's strength and where it comes from
// sideways and vertically. And the mean shapes carry fine detail that is albedo carved in
// by photometric stereo, not relief: the normals are those of the shape smoothed by
// `normal_sigma_px`, the scale of the nose, cheeks and brow that light shades.
//
// The albedo is uniform unless `model_albedo`: photometric stereo cannot split a
// single-session collection (a driver's own clip, most drivers) into albedo and light, and
// its albedo there moves the fit anywhere; skin is near uniform at the scale of a light,
// and the same bias (brows, lips) on both faces cancels in the relighting's ratio.
#pragma once

#include <optional>

#include <opencv2/core.hpp>

#include "config/config.hpp"
#include "face/canonical.hpp"
#include "model/persona_model.hpp"

namespace persona {

/// (ambient, x, y, z) in the canonical frame (+z towards the viewer, y up), in the gray
/// levels of the image it was fitted to per unit of its model's (relative) albedo.
using Illumination = cv::Vec4f;

struct LightFitParams {
  double frontal_ratio = 0.5;  ///< l3 / l0 of every fitted light
  double normal_sigma_px = 4;  ///< Gaussian width (grid px) of the shape's smoothing
  bool model_albedo = false;   ///< the model's photometric-stereo albedo (false: uniform)
  int step = 2;                ///< every step-th pixel of the mask, in both directions
  double min_intensity = 12;   ///< gray levels below: shadow, left out
  double max_intensity = 245;  ///< above: a highlight, left out
  int min_pixels = 64;         ///< fewer usable pixels: no light

  /// [lighting].
  static LightFitParams from_config(const Config& cfg);
};

/// The albedo lights are fitted with: the model's, or a uniform one on its grid.
cv::Mat1f light_albedo(const PersonaModel& model, const LightFitParams& params);

/// The normals lights are fitted and shaded with: of `depth` smoothed by normal_sigma_px.
cv::Mat3f lighting_normals(const cv::Mat1f& depth, const CanonicalGrid& grid,
                           const LightFitParams& params);

/// The least-squares light of `gray` (0-255, the grid's size) over the `mask` pixels, given
/// the model's albedo and unit normals there (lighting_normals), its frontal part
/// frontal_ratio times its ambient. Empty where too few pixels are usable or the normals do
/// not span the three terms.
std::optional<Illumination> estimate_light(const cv::Mat1f& gray, const cv::Mat1b& mask,
                                           const cv::Mat1f& albedo, const cv::Mat3f& normals,
                                           const LightFitParams& params = {});

/// The BGR image's luma (Rec. 601), 0-255 floats, of an 8-bit or float image.
cv::Mat1f luma(const cv::Mat& bgr);

/// exp(-|a/|a| - b/|b||^2 / 2 sigma^2): near 1 when the light falls from the same direction
/// with the same share of ambient, whatever the exposure or either model's albedo scale.
double light_similarity(const Illumination& a, const Illumination& b, double sigma);

/// l . (1, n) at every pixel: the shading of the normals under the light, unclamped.
void shading(const cv::Mat3f& normals, const Illumination& light, cv::Mat1f& out);

/// Unit normals of a surface given as a 3-D point per grid pixel (cm; x right, y up, as
/// CanonicalGrid::point), from central differences, +z towards the viewer. Of a depth map's
/// points they are face/canonical's shape_normals.
void surface_normals(const cv::Mat3f& points, cv::Mat3f& normals);

}  // namespace persona
