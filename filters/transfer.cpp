#include "filters/transfer.hpp"

namespace persona {

TransferStage::TransferStage(const PersonaModel& driver, const PersonaModel& puppet,
                             const TransferParams& params,
                             const CorrespondenceParams& correspondence)
    : transfer_(grid_surface(driver.mean_depth, driver.mask, driver.grid),
                grid_surface(puppet.mean_depth, puppet.mask, puppet.grid),
                grid_correspondence(driver, puppet, correspondence), params) {}

void TransferStage::process(FrameRecord& frame) {
  if (frame.driver_delta.empty()) {
    frame.puppet_displacement.release();
    return;
  }
  frame.puppet_displacement = transfer_.process(frame.driver_delta).clone();
}

}  // namespace persona
