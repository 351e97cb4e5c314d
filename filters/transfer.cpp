#include "filters/transfer.hpp"

#include <limits>

#include "transfer/roughness.hpp"

namespace persona {

TransferStage::TransferStage(const PersonaModel& driver, const PersonaModel& puppet,
                             const TransferParams& params,
                             const CorrespondenceParams& correspondence)
    : transfer_(grid_surface(driver.mean_depth, driver.mask, driver.grid),
                grid_surface(puppet.mean_depth, puppet.mask, puppet.grid),
                grid_correspondence(driver, puppet, correspondence), params),
      driver_mask_(driver.mask),
      puppet_mask_(puppet.mask) {}

void TransferStage::process(FrameRecord& frame) {
  if (frame.driver_delta.empty()) {
    frame.puppet_displacement.release();
    frame.roughness = std::numeric_limits<double>::quiet_NaN();
    return;
  }
  if (frame.new_track) transfer_.reset();  // its foot searches and ROF warm-start per track
  frame.puppet_displacement = transfer_.process(frame.driver_delta).clone();
  // A still driver has no roughness to compare with.
  const double driver = laplacian_energy(frame.driver_delta, driver_mask_);
  frame.roughness = driver > 1e-12
                        ? laplacian_energy(frame.puppet_displacement, puppet_mask_) / driver
                        : std::numeric_limits<double>::quiet_NaN();
}

}  // namespace persona
