// The composite's colour match: the rendered puppet face's colour taken to the driver's skin
// under and around it, so that the face meets the frame without a step in colour or light.
//   "gain"  one gain per BGR channel, the covered pixels' mean to the driver's there, clamped
//           to 0.5-2 (persona's first composite);
//   "rct"   Reinhard et al. 2001's transfer in CIELAB: each channel's mean and standard
//           deviation over the puppet's skin moved to the driver's skin's;
//   "local" a coarse colour field: at every point of the face, the puppet skin's local mean
//           (a Gaussian of `sigma` face widths) moved to the driver skin's there, in CIELAB. The
//           driver's skin counts under the face and in a ring around it (temples, jaw, neck);
//           hair, beard, glasses and shadow fall outside its colour (src/face/skin_colour.hpp),
//           and so do the puppet's eyes, brows and lips. Detail finer than sigma stays the
//           puppet's: its wrinkles and creases, under the driver's light and colour. It is
//           applied as a gain on luma (black stays black, dark brows dark) with a shoulder
//           above the target (a puppet's sheen under a paler driver's light does not clip to
//           white), and a shift of chroma per unit luma (highlights keep the skin's hue).
// Every mode is smoothed over time (the share `smoothing` of the last frame's kept); the
// local field lives on a small grid over the face's box, so it moves with the face.
#pragma once

#include <string>

#include <opencv2/core.hpp>

#include "face/skin_colour.hpp"

namespace persona {

enum class ColourMode { gain, rct, local };

struct ColourMatchParams {
  ColourMode mode = ColourMode::local;
  double sigma = 0.12;     ///< "local": the field's scale, in face-box widths
  double ring = 0.15;      ///< "local": the ring of driver skin around the face, in widths
  double smoothing = 0.8;  ///< share of the previous frame's match kept
  bool skin_map = true;    ///< make driver_skin() (the composite's rim needs it)
  static ColourMode mode_of(const std::string& name);  ///< throws on an unknown name
};

class ColourMatch {
 public:
  explicit ColourMatch(const ColourMatchParams& params) : params_(params) {}
  /// Forget the last frames (a new shot: another light).
  void reset() { ready_ = false; }
  /// Matches `colour` (the face drawn over `box` of `frame`, BGR 0-255, with `coverage` 0-1)
  /// to `frame`'s skin, in place.
  void apply(const cv::Mat3b& frame, const cv::Rect& box, const cv::Mat1f& coverage,
             cv::Mat3f& colour);
  /// Where the last frame showed the driver's skin over the box (0-1, smooth; with
  /// `skin_map` only): the blend keeps the frame's hair, glasses and background at the rim.
  const cv::Mat1f& driver_skin() const { return skin_; }

 private:
  // Both faces at a working scale over the box and its ring, in CIELAB, with their skins;
  // kept between frames so that its buffers are reused.
  struct Working {
    cv::Rect ring, inner;  // the ring's rectangle in the frame; the box inside it
    cv::Size padded;       // the ring padded to whole cells
    cv::Rect inner_work;   // the box at the working scale
    double sigma = 1;      // "local": the field's Gaussian, in working pixels
    int cells = 1;         // "local": working pixels per cell of its local means, each way
    cv::Mat3b driver_full, driver_bgr, puppet_full, puppet_bgr;
    cv::Mat1f cover;
    cv::Mat3f driver, puppet;
    SkinColour driver_skin, puppet_skin;
    cv::Mat1f wd, wp;  // 1 where each shows its skin (the puppet: where it fully covers)
  };
  void prepare(const cv::Mat3b& frame, const cv::Rect& box, const cv::Mat1f& coverage,
               const cv::Mat3f& colour);
  void apply_gain(const cv::Mat3b& driver, const cv::Mat1f& coverage, cv::Mat3f& colour);
  void apply_rct(cv::Mat3f& colour);
  void apply_local(cv::Mat3f& colour);
  void driver_skin_over();
  /// The running state blended with this frame's (or set, on the first frame).
  void smooth(cv::Mat& state, const cv::Mat& now);

  ColourMatchParams params_;
  bool ready_ = false;
  Working work_;
  cv::Mat gain_;         // "gain": 1x3 per channel; "rct": 2x3 (scale, offset) per Lab channel
  cv::Mat field_;        // "local": the transfer field on a grid over the face's box and ring
  cv::Mat1f skin_;       // a view on skin_full_
  cv::Mat1f skin_full_;  // the skin map over the padded ring (grows, never shrinks)
  cv::Mat4f upsampled_;  // "local": the field over it (likewise)
  cv::Mat3f lab_;        // "rct": the face in CIELAB
};

}  // namespace persona
