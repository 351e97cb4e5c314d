// A persona model (DESIGN §3): a person's mean 3-D shape on the canonical grid and the
// texture bank of their aligned photos, everything the online stages need.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "face/canonical.hpp"

namespace persona {

/// One photo of the collection, aligned onto the canonical grid (DESIGN §3.6).
struct AlignedPhoto {
  std::string source;                  ///< file name, "#frame" appended for video frames
  cv::Mat3b texture;                   ///< the photo warped onto the grid (BGR)
  cv::Mat1b visible;                   ///< 255 where the photo saw the face
  std::vector<cv::Point2f> fiducials;  ///< its 68 landmarks on the grid, F^i (before TPS)
  /// Collection-Flow displacement D^i, texture(x) = tps_aligned(x + D^i(x)), in grid
  /// pixels as half floats (CV_16FC2): sub-pixel flows lose nothing that matters.
  cv::Mat flow;
  /// The photo frontalized onto the grid before any non-rigid alignment, in the frame of
  /// `fiducials`: texture(x) = frontal(T(x + D^i(x))) with T the smooth TPS from the mean
  /// fiducials to these. The expression mode warps it straight to a target expression, so
  /// that an open mouth is not first closed onto the mean's (format 2; empty when read
  /// from a format-1 file).
  cv::Mat3b frontal;
  cv::Mat1b frontal_visible;  ///< 255 where `frontal` saw the face
  cv::Vec3f angles;           ///< head yaw, pitch, roll in the photo, degrees
};

/// Photos seen by `persona build` that did not make it into the model, by reason.
using RejectionCounts = std::map<std::string, int>;

/// The largest appearance subspace a model may have (paper: 4).
inline constexpr int kMaxAppearanceRank = 16;

struct PersonaModel {
  /// Bumped on every incompatible change of the file layout (io/model_file).
  static constexpr std::uint32_t kFormatVersion = 2;
  /// The format of the file it was read from (io::write_model writes kFormatVersion).
  std::uint32_t format_version = kFormatVersion;

  CanonicalGrid grid;
  cv::Mat1b mask;                           ///< face region on the grid (the template's)
  cv::Mat1f mean_depth;                     ///< M, cm
  cv::Mat1f albedo;                         ///< relative albedo from photometric stereo
  std::vector<cv::Point2f> mean_fiducials;  ///< mean F^i over the photos, 68, on the grid

  /// Rank-k appearance subspace of the aligned gray photos ([14], [15]): basis rows are
  /// images over the full grid (k x width*height, 1 <= k <= kMaxAppearanceRank), with the
  /// stack's singular values.
  cv::Mat1f appearance_basis;
  std::vector<float> singular_values;
  double conditioning = 0;  ///< sigma_4 / sigma_1 of the stack: lighting variation
  /// How much of the mean shape comes from the photos (1) rather than the template (0).
  double shape_from_photos = 1;

  /// Average texture after each stage of the alignment (paper fig. 6): frontalized only,
  /// + TPS, + dense Collection Flow, and the eq. 3 multi-scale blend at the mean expression.
  cv::Mat3b average_frontal, average_tps, average_dense, average_multiscale;

  std::vector<AlignedPhoto> photos;
  RejectionCounts rejected;
  std::string params;  ///< the effective configuration it was built with (TOML)
};

}  // namespace persona
