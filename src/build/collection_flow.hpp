// Dense alignment of a photo collection by Collection Flow ([15], DESIGN §3.4): project
// every aligned photo onto the stack's low-rank appearance subspace (same lighting,
// average expression), flow the photo to its projection, re-warp, and iterate.
#pragma once

#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "config/config.hpp"

namespace persona {

struct CollectionFlowParams {
  int rank = 4;                ///< appearance subspace rank
  int iterations = 3;          ///< project -> flow -> re-warp rounds
  std::string method = "dis";  ///< "dis" or "deepflow"
  double alpha = 20;           ///< smoothness of DIS's variational refinement
  double max_flow_px = 12;     ///< per-iteration flow clamp

  static CollectionFlowParams from_config(const Config& cfg);
};

/// A photo being aligned: its gray source image, the warp that brings it onto the grid
/// so far (grid pixel -> source pixel) and where that warp is valid.
struct FlowPhoto {
  cv::Mat1f source;        ///< gray, 0-255, any size
  cv::Mat2f base_map;      ///< grid -> source (frontalization and TPS)
  cv::Mat1b base_valid;    ///< 255 where base_map saw the face
  cv::Mat2f displacement;  ///< D: the photo on the grid is source(base_map(x + D(x)))
};

/// The photo on the grid under its current displacement (gray) and its validity.
void warp_flow_photo(const FlowPhoto& p, cv::Mat1f& image, cv::Mat1b& valid);

/// Runs Collection Flow on `photos` (at least rank + 1 of them), updating each
/// displacement; `mask` is the face region the subspace is computed on.
void collection_flow(std::vector<FlowPhoto>& photos, const cv::Mat1b& mask,
                     const CollectionFlowParams& params);

/// Composes displacements: the field E with x + E(x) = y + D(y), y = x + f(x).
cv::Mat2f compose_displacement(const cv::Mat2f& f, const cv::Mat2f& D);

}  // namespace persona
