// The puppet's expression-dependent texture, frame by frame (paper §5, eq. 2-3; DESIGN
// §4.6). Everything that does not depend on the frame is computed once per model: each
// photo's Laplacian pyramid, its detail response L^i and visibility, and the uniform part of
// eq. 3 summed over the whole collection. Per frame only the expression term remains, and it
// is summed over the K photos most similar to the target expression: the weights of eq. 3
// are then exact for those K and for the uniform term of every photo, and drop only the
// expression term of the photos whose similarity is smallest.
//
// In the expression mode (paper fig. 5) the blend is made in the target expression's frame:
// each of the K photos is warped there from its frontalized image in one resampling (the
// smooth TPS from the target to the mean fiducials, then its own alignment to the mean), and
// its pyramid, L^i and visibility are computed from that warped photo; the precomputed
// uniform sums, being low-pass, are moved there by the same TPS.
#pragma once

#include <cstdint>
#include <optional>
#include <vector>

#include <opencv2/core.hpp>

#include "config/config.hpp"
#include "math/tps.hpp"
#include "model/persona_model.hpp"
#include "texture/lighting.hpp"
#include "texture/mouth_interior.hpp"
#include "texture/pyramid.hpp"

namespace persona {

enum class TextureMode {
  neutral,    ///< photos stay on the mean shape; the mesh carries the geometry (puppetry)
  expression  ///< the photos are warped to the target fiducials and blended there (fig. 5)
};

struct TextureParams {
  int levels = 5;                  ///< Laplacian pyramid levels p
  ExpressionWeightParams weights;  ///< alpha, beta, tau, sigma of eq. 3
  int top_k = 8;                   ///< photos whose expression term is summed per frame
  double smoothing = 0.6;          ///< share of the previous frame's similarities kept
  TextureMode mode = TextureMode::neutral;
  double tps_lambda = 10;       ///< eq. 1 smoothing of the expression mode's warps
  int visibility_erode_px = 4;  ///< grid px of each photo's visible rim left out
  int tps_step = 4;             ///< grid px between the warp's exact TPS nodes (bilinear between)
  /// Expression mode: Gaussian width of the edge of the target's inner-lip polygon, inside
  /// which the texture is the expression term alone (grid px).
  double mouth_feather_px = 1.5;
  /// Grid px around the model's face mask where the neutral blend is computed (all of the
  /// grid for a model without a mask, and in the expression mode, whose texture coordinates
  /// move with the expression); beyond, the texture is the collection's mean. Whatever samples
  /// the texture must stay within this margin (the render's mesh: render.mesh_step).
  int region_margin_px = 8;
  /// Width of the light similarity (texture/lighting.hpp) that multiplies each photo's
  /// expression term of eq. 3, so that photos lit like the driver count more; 0: the
  /// paper's eq. 3.
  double light_sigma = 0;
  LightFitParams light_fit;      ///< how the photos' lights are fitted
  MouthInteriorParams interior;  ///< the neutral mode's mouth interior

  static TextureParams from_config(const Config& cfg);
};

/// F^T = F̄_P + (F_D - F̄_D): the puppet's mean fiducials moved as the driver's moved from
/// its own mean (all on the canonical grid, same indices).
std::vector<cv::Point2f> target_fiducials(const std::vector<cv::Point2f>& puppet_mean,
                                          const std::vector<cv::Point2f>& driver_now,
                                          const std::vector<cv::Point2f>& driver_mean);

class ExpressionTexture {
 public:
  /// Precomputes the bank of `model`'s photos. Throws std::runtime_error for a model without
  /// photos (or, in the expression mode, without their frontalized images) and
  /// std::invalid_argument for parameters out of range.
  ExpressionTexture(const PersonaModel& model, const TextureParams& params);

  /// The texture for a target expression given as the 49 fiducials (kFiducialIndices order)
  /// on the grid, lit as `light` (the driver's, if known; used when light_sigma > 0): BGR,
  /// 0-255, the grid's size. Similarities are smoothed over the calls since the last
  /// reset(). The result is kept across calls while referenced: a copy of the Mat header
  /// stays valid (later calls write new buffers).
  const cv::Mat3f& synthesize(const std::vector<cv::Point2f>& target49,
                              const std::optional<Illumination>& light = std::nullopt);

  /// Expression mode: where the last texture holds each point of the mean grid (the smooth
  /// TPS from the mean fiducials to the target's, in grid px), so that a mesh drawn with
  /// these texture coordinates shows each point's own texture; empty in the neutral mode.
  /// Kept across calls like the texture.
  const cv::Mat2f& texture_coordinates() const { return uv_; }

  /// Forget the temporal state (the next frame is not smoothed towards the last one).
  void reset() { smoothed_.clear(); }

  /// The similarities the last synthesize() used (after smoothing), one per photo.
  const std::vector<double>& similarity() const { return smoothed_; }
  /// The photos whose expression term the last synthesize() summed, most similar first.
  const std::vector<int>& contributors() const { return top_; }
  /// The eq. 3 weights of photo i at `level` for the last synthesize(), normalised over the
  /// photos (with K = all photos these are exactly eq. 3's, times visibility); 0 outside
  /// the region the blend computes (see TextureParams::region_margin_px). Neutral mode only.
  cv::Mat1f weight(int photo, int level) const;
  int photos() const { return static_cast<int>(photo49_.size()); }

 private:
  /// A run of region pixels on one row of a level: [x0, x1) on row y.
  struct Run {
    int y, x0, x1;
  };
  /// A photo's level over the region's pixels (runs in order): R = L^alpha x visibility,
  /// and the band in steps of 1/128 gray level (a 0-255 photo's bands lie within +-255),
  /// each channel a plane, so that the sum over the photos vectorises. The blend is a convex
  /// combination of the bands, so the steps move it by 1/256 gray level at most per level.
  struct Band {
    std::vector<float> response;
    std::vector<std::int16_t> band;  // channel c of region pixel p at c x pixels + p
  };
  using Term = std::pair<const Band*, float>;  // a photo's band and its coefficient
  /// Per pixel of a level, the sums over the whole collection: (R band_c, R) of the uniform
  /// term, then the visibility-weighted mean band (c = 0-2), for where no photo has weight.
  static constexpr int kSums = 7;
  /// Level `level` of the collapse into collapsing_[level]: upsampled_[level] plus the blend
  /// of the sums U (kSums planes over the region, the uniform ones scaled by cu) and
  /// `terms`; the mean band outside the region.
  void blend_level(int level, float cu, const float* U, const std::vector<Term>& terms);
  /// A kSums-channel image of level l over the region's pixels, planar (channel c at c x
  /// pixels).
  std::vector<float> planar(int level, const cv::Mat& sums) const;
  /// b = photo's level over the region: R = response^alpha x visibility, the band quantised.
  void fill_band(int level, const cv::Mat1f& response, const cv::Mat1f& visibility,
                 const cv::Mat3f& band, Band& b) const;
  /// Expression mode: photo i warped to the target by `to_mean_coarse` (target grid -> mean
  /// grid, at half size, see move_to_target), as bands over the region, and as an image
  /// with its visibility.
  void warp_photo(int photo, const cv::Mat2f& to_mean_coarse, std::vector<Band>& bands,
                  cv::Mat3f& photo_out, cv::Mat1f& visibility) const;
  /// Expression mode: the target's inner-lip polygon of `texture` from the K warped photos
  /// alone, weighted by their similarities k.
  void fill_mouth(const std::vector<cv::Point2f>& target49, const std::vector<double>& k,
                  cv::Mat3f& texture) const;
  /// Expression mode: warped_bands_, warped_photo_, warped_visible_, warped_uniform_,
  /// warped_average_ and uv_ for a target.
  void move_to_target(const std::vector<cv::Point2f>& target49);

  const PersonaModel& model_;
  TextureParams params_;
  std::vector<std::vector<Run>> runs_;       // [level]: the pixels the blend computes
  std::vector<int> pixels_;                  // [level]: how many
  std::vector<std::vector<Band>> bands_;     // [photo][level], level 0 unused
  std::vector<std::vector<float>> uniform_;  // [level]: the kSums sums, planar, the bands
                                             // exact
  std::vector<cv::Mat3f> average_band_;      // [level]: visibility-weighted mean band
  // Expression mode: per photo, the map from the mean grid into its frontalized image
  // (T_i(x + D_i(x))) and that image with its eroded visibility as a fourth channel; per
  // level, the kSums sums as an image over the whole grid.
  std::vector<cv::Mat2f> to_frontal_;
  std::vector<cv::Mat_<cv::Vec4b>> frontal_;
  std::vector<cv::Mat> uniform_image_;
  std::vector<cv::Point2f> mean49_;
  // The texture coordinates' TPS starts from the mean fiducials every frame: factorised and
  // tabulated at the grid's nodes on the first.
  std::optional<TpsSystem> uv_system_;
  std::optional<TpsNodes> uv_nodes_;
  std::vector<std::vector<cv::Point2f>> photo49_;         // F^i
  std::vector<std::optional<Illumination>> photo_light_;  // each photo's, when light_sigma > 0
  std::vector<double> smoothed_;
  std::vector<int> top_;
  std::vector<double> scale_;  // per level, the factor the last call's weights were scaled by
  std::vector<cv::Mat3f> collapsing_;  // [level]: the collapse's partial sums (the last is
                                       // the texture)
  std::vector<cv::Mat3f> upsampled_;   // [level], scratch
  std::vector<float> sum_;             // one run's (num_c, den), planar, scratch
  // Expression mode scratch: the K photos' warped bands [j][level], per level the uniform
  // sums moved to the target, and the coarsest mean band moved there.
  std::vector<std::vector<Band>> warped_bands_;
  std::vector<cv::Mat3f> warped_photo_;
  std::vector<cv::Mat1f> warped_visible_;
  std::vector<std::vector<float>> warped_uniform_;
  cv::Mat3f warped_average_;
  cv::Mat2f uv_;
};

}  // namespace persona
