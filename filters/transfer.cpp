#include "filters/transfer.hpp"

#include <limits>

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
}

}  // namespace persona
