// Does a composite look like a real video where the face meets the frame? The realism
// figures of `persona eval`: the seam's gradient across the border, the colour step at it,
// and pale blotches on the face. They need nothing of how the output was made: the region
// the output replaced is where it differs from its driver, so any tool's output is measured
// the same way.
#pragma once

#include <limits>
#include <vector>

#include <opencv2/core.hpp>

#include "config/config.hpp"

namespace persona::eval {

struct RealismParams {
  double changed_level = 8;          ///< a colour difference (0-255) that is a replacement
  double changed_low = 5;            ///< one that continues it (above re-encoding's noise)
  int changed_grow_px = 32;          ///< how far a replacement is followed as it fades
  int band_px = 3;                   ///< the seam band: this far either side of the border
  int ring_px = 8;                   ///< width of the colour rings beyond the band
  double highlight_sigma = 8;        ///< grid px: the neighbourhood a blotch stands out of
  double highlight_quantile = 0.95;  ///< of the photos' stand-out, per canonical pixel
  int highlight_margin_px = 16;      ///< grid px of the face's rim not counted (the seam's)

  /// [eval] changed_level, changed_low, changed_grow_px, seam_band_px, colour_ring_px,
  /// highlight_sigma, highlight_quantile, highlight_margin_px.
  static RealismParams from_config(const Config& cfg);
};

/// Where `output` replaced `driver` around a face (`face`: the driver's landmark hull, 255
/// inside): the pixels whose colour, both frames blurred by a pixel against compression
/// noise, differs by changed_level or more, followed up to changed_grow_px further out while
/// it differs by changed_low (a blend fading the change out ends where the change does),
/// closed, the component that covers most of the face, its holes filled. Empty when the
/// output left the face alone, or changed nearly all of the face's surroundings (a face drawn
/// on a background is no composite).
cv::Mat1b replaced_region(const cv::Mat3b& driver, const cv::Mat3b& output, const cv::Mat1b& face,
                          const RealismParams& params);

/// Mean squared gray-level derivative across a region's border (along its normal), within
/// band_px of it, in each frame. A blend that carries the frame's own frequencies reads as
/// the driver does; a step or a visible ramp reads higher.
struct SeamEnergy {
  double output = std::numeric_limits<double>::quiet_NaN();
  double driver = std::numeric_limits<double>::quiet_NaN();
};
SeamEnergy seam_energy(const cv::Mat3b& driver, const cv::Mat3b& output, const cv::Mat1b& region,
                       const RealismParams& params);

/// CIEDE2000 colour difference of two CIELAB colours (L 0-100) (Sharma, Wu, Dalal 2005).
double ciede2000(const cv::Vec3d& lab1, const cv::Vec3d& lab2);

/// The colour step at the border: in sectors around the region's centre, CIEDE2000 between
/// the mean colour of a ring just inside the border and one just outside it, on the pixels
/// where the driver shows skin (its face's colour: hair, glasses and background are left
/// out), the output's minus the driver's at the same pixels; the median over the sectors.
/// 0: the face meets the frame as the driver's own face does. NaN with fewer than four
/// sectors to measure.
double border_colour_difference(const cv::Mat3b& driver, const cv::Mat3b& output,
                                const cv::Mat1b& region, const cv::Mat1b& face,
                                const RealismParams& params);

/// Pale blotches on the canonical grid: a skin pixel (the face's own colour, where it was
/// seen) stands out when its lightness exceeds its skin neighbourhood's (Gaussian,
/// highlight_sigma) by more than the puppet's own photos do there
/// (their highlight_quantile, the largest within 2 px, since an observed face is aligned to
/// a pixel or two), away from the face's rim. The photos' own share under the same test is
/// the yardstick.
class HighlightReference {
 public:
  /// The puppet's aligned photos and where each saw the face; `mask` the face on the grid.
  HighlightReference(const std::vector<cv::Mat3b>& photos, const std::vector<cv::Mat1b>& visible,
                     const cv::Mat1b& mask, const RealismParams& params);
  /// Share of the skin pixels of a canonical texture that stand out; NaN when none can be
  /// measured.
  double share(const cv::Mat3b& texture, const cv::Mat1b& visible) const;
  /// The pixels of a canonical texture that stand out (255).
  cv::Mat1b standing_out(const cv::Mat3b& texture, const cv::Mat1b& visible) const;
  /// The mean share of the photos themselves.
  double photos_share() const { return photos_share_; }

 private:
  struct Standout {
    cv::Mat1b skin;    // the seen face's skin
    cv::Mat1f excess;  // lightness over the neighbourhood's
  };
  Standout standout(const cv::Mat3b& texture, const cv::Mat1b& visible) const;

  double sigma_;
  cv::Mat1b face_;       // the face on the grid
  cv::Mat1b measured_;   // where enough photos saw it to set a threshold
  cv::Mat1f threshold_;  // per canonical pixel
  double photos_share_ = std::numeric_limits<double>::quiet_NaN();
};

}  // namespace persona::eval
