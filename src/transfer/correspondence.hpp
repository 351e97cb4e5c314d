// The driver <-> puppet grid correspondence (paper §4, [15]): the puppet's 2-D average is
// projected onto the driver's rank-4 appearance subspace, which gives the driver's face
// under the puppet's light; the optical flow between that projection and the puppet's
// average then matches the two faces feature by feature, lighting set aside. The flow starts
// from the thin-plate spline between the two models' mean fiducials (eyes on eyes, mouth on
// mouth) and is refined variationally from there, as the driver's own flow is: two faces'
// smooth averages leave a patch search little to hold on to, and its mismatches folded the
// correspondence, which folded the puppet's mesh.
#pragma once

#include "config/config.hpp"
#include "flow/variational_refinement.hpp"
#include "model/persona_model.hpp"
#include "transfer/deformation_transfer.hpp"

namespace persona {

struct CorrespondenceParams {
  double tps_lambda = 10;      ///< smoothing of the fiducials' spline (math/tps.hpp)
  double outline_step_px = 8;  ///< the face's outline holds the spline every this many grid px
  VariationalParams refine;    ///< the refinement's weights and iterations

  /// [correspondence].
  static CorrespondenceParams from_config(const Config& cfg);
};

/// Computed once per driver/puppet pair. Both models must share the canonical grid size.
GridCorrespondence grid_correspondence(const PersonaModel& driver, const PersonaModel& puppet,
                                       const CorrespondenceParams& params);

}  // namespace persona
