// transfer: the driver's deformation moved onto the puppet's mean mesh with the paper's
// magnitude adjustment and ROF denoising (DESIGN §4.5; src/transfer/). Serial: the ROF
// solve is warm-started from the previous frame. Each frame's roughness (the puppet's
// displacement's over the driver's field) and mouth gaps (the driver's and the deformed
// puppet's inner-lip opening) go with it, for the run's statistics.
#pragma once

#include "filters/stage.hpp"
#include "transfer/correspondence.hpp"
#include "transfer/deformation_transfer.hpp"

namespace persona {

class TransferStage : public Stage {
 public:
  /// The correspondence is computed here, once for the pair; the puppet's displacements
  /// start from its rest (transfer/rest_expression.hpp; empty: its mean).
  TransferStage(const PersonaModel& driver, const PersonaModel& puppet,
                const TransferParams& params, const CorrespondenceParams& correspondence,
                const cv::Mat2f& rest_offset);
  std::string name() const override { return "transfer"; }
  bool serial() const override { return true; }
  FrameFormat configure(const FrameFormat& input) override {
    transfer_.reset();
    return input;
  }
  void process(FrameRecord& frame) override;
  const DeformationTransfer& transfer() const { return transfer_; }

 private:
  DeformationTransfer transfer_;
  const PersonaModel &driver_, &puppet_;  // their mean shapes, for the run's figures
  cv::Mat3f scratch_;                     // the roughness's decomposed fields
};

}  // namespace persona
