// The driver <-> puppet grid correspondence (paper §4, [15]): the puppet's 2-D average is
// projected onto the driver's rank-4 appearance subspace, which gives the driver's face
// under the puppet's light; the optical flow between that projection and the puppet's
// average then matches the two faces feature by feature, lighting set aside.
#pragma once

#include "model/persona_model.hpp"
#include "transfer/deformation_transfer.hpp"

namespace persona {

struct CorrespondenceParams {
  double alpha = 20;  ///< smoothness of DIS's variational refinement
};

/// Computed once per driver/puppet pair. Both models must share the canonical grid size.
GridCorrespondence grid_correspondence(const PersonaModel& driver, const PersonaModel& puppet,
                                       const CorrespondenceParams& params);

}  // namespace persona
