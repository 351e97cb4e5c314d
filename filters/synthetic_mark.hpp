// mark: a visible "synthetic" label in a corner of every puppet frame ([run] visible_mark).
// The container metadata says so always; this says it to whoever only sees the picture.
#pragma once

#include <string>

#include "filters/stage.hpp"

namespace persona {

class SyntheticMarkStage : public Stage {
 public:
  explicit SyntheticMarkStage(std::string text) : text_(std::move(text)) {}
  std::string name() const override { return "mark"; }
  bool serial() const override { return false; }
  FrameFormat configure(const FrameFormat& input) override;
  void process(FrameRecord& frame) override;

 private:
  std::string text_;
  double scale_ = 0.5;
  int thickness_ = 1;
};

}  // namespace persona
