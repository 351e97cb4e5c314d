// The puppet's texture shaded as the driver's light would shade its deformed face (paper
// §7's relighting; texture/lighting.hpp for the light model). The texture already carries
// its photos' light: it is divided by its own shading (its effective light, fitted to it,
// on the mean shape's normals) and multiplied by the driver's light on the deformed mesh's
// normals, the driver's light scaled so that the face's mean shading is kept (the colour
// match sets the level). What the ratio changes is where light falls: the side of the face
// the driver's light comes from, and the shading a mouth opening or a raised cheek gets.
#pragma once

#include "config/config.hpp"
#include "model/persona_model.hpp"
#include "texture/lighting.hpp"

namespace persona {

struct RelightParams {
  double strength = 1;     ///< 0: the texture as it is; 1: the whole ratio
  double max_ratio = 2;    ///< the ratio is kept within [1 / max_ratio, max_ratio]
  double smoothing = 0.6;  ///< share of the previous frame's (unit) driver light kept
  LightFitParams fit;      ///< the lights' model; its normal_sigma_px smooths the deformed mesh too

  static RelightParams from_config(const Config& cfg);
};

class Relighting {
 public:
  /// The puppet's albedo, mean shape and mask. Throws std::runtime_error for a model without
  /// albedo or depth and std::invalid_argument for parameters out of range.
  Relighting(const PersonaModel& puppet, const RelightParams& params);

  /// `texture` (BGR, 0-255, the grid's size) as lit by `driver_light` on the mean mesh
  /// displaced by `displacement` (cm, empty: the mean mesh). `texture_uv`: where the texture
  /// holds each mean-grid point (expression mode; empty: the mean grid itself). The
  /// driver's light is smoothed over the calls since the last reset(). Writes `out` (not in
  /// place); where the texture's own light cannot be fitted, out is the texture.
  void apply(const cv::Mat3f& texture, const cv::Mat2f& texture_uv,
             const Illumination& driver_light, const cv::Mat3f& displacement, cv::Mat3f& out);

  /// Forget the smoothed light.
  void reset() { smoothed_.reset(); }

  /// The last apply()'s ratio on the texture's grid (1 where it changed nothing).
  const cv::Mat1f& ratio() const { return ratio_; }
  /// The last apply()'s effective light of the texture, if it could be fitted.
  const std::optional<Illumination>& texture_light() const { return texture_light_; }

 private:
  /// `full` on the halved grid (area averages).
  void halve(const cv::Mat& full, cv::Mat& half) const;
  /// The normals of `points` smoothed as the lights' normals are (lighting_normals).
  void smooth_surface(const cv::Mat3f& points, cv::Mat3f& normals);

  // The shading is smooth (normals of a smoothed shape): it is computed on the grid halved,
  // with the fit's sampling and smoothing halved to match, and the ratio resized back.
  const PersonaModel& puppet_;
  RelightParams params_;
  cv::Size coarse_;
  LightFitParams fit_;  // params_.fit on the halved grid
  cv::Mat1f albedo_;    // for the texture's light (light_albedo)
  cv::Mat3f points_;    // the mean mesh's vertices (cm)
  cv::Mat3f normals_;   // and normals
  cv::Mat1b mask_;      // the face
  cv::Mat1f spread_;    // the mask (0-1) blurred: the ratio is carried beyond it
  std::optional<Illumination> smoothed_, texture_light_;
  cv::Mat3f deformed_, smoothed_points_, deformed_normals_;
  cv::Mat1f gray_, own_, lit_, coarse_ratio_, spread_ratio_;
  cv::Mat1f ratio_, warped_;  // on the full grid
  cv::Mat2f inverse_uv_;
};

}  // namespace persona
