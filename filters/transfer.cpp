#include "filters/transfer.hpp"

#include <limits>

#include "face/landmarks.hpp"
#include "transfer/moved_landmarks.hpp"
#include "transfer/roughness.hpp"

namespace persona {

TransferStage::TransferStage(const PersonaModel& driver, const PersonaModel& puppet,
                             const TransferParams& params,
                             const CorrespondenceParams& correspondence,
                             const cv::Mat2f& rest_offset)
    : transfer_(grid_surface(driver.mean_depth, driver.mask, driver.grid),
                grid_surface(puppet.mean_depth, puppet.mask, puppet.grid),
                grid_correspondence(driver, puppet, correspondence), params),
      driver_(driver),
      puppet_(puppet) {
  transfer_.set_rest(rest_offset);
}

void TransferStage::process(FrameRecord& frame) {
  if (frame.driver_delta.empty()) {
    frame.puppet_displacement.release();
    frame.roughness = std::numeric_limits<double>::quiet_NaN();
    frame.mouth_gaps = {frame.roughness, frame.roughness};
    return;
  }
  if (frame.new_track) transfer_.reset();  // its foot searches and ROF warm-start per track
  frame.puppet_displacement = transfer_.process(frame.driver_delta).clone();
  // A still driver has no roughness to compare with. Its field is a lifted flow (driver_flow):
  // no height off its surface, only its components along the face count.
  const double driver = laplacian_energy(frame.driver_delta, driver_.mask, 2);
  frame.roughness = driver > 1e-12 ? shape_roughness(frame.puppet_displacement, puppet_.mean_depth,
                                                     puppet_.grid, puppet_.mask, scratch_) /
                                         driver
                                   : std::numeric_limits<double>::quiet_NaN();
  // The mouth's opening, as eval measures it on the videos, here on the geometry.
  if (frame.driver_fiducials.size() == kFiducials) {
    std::vector<cv::Point2f> driver(kLandmarks);
    for (int k = 0; k < kFiducials; ++k) driver[kFiducialIndices[k]] = frame.driver_fiducials[k];
    const auto puppet =
        moved_landmarks(puppet_.mean_fiducials, frame.puppet_displacement, puppet_.grid);
    frame.mouth_gaps = {inner_lip_gap(driver) / inter_ocular(driver),
                        inner_lip_gap(puppet) / inter_ocular(puppet)};
  }
}

}  // namespace persona
