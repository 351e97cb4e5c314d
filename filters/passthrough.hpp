// `--mode passthrough`: frames cross the graph untouched, which measures the I/O floor.
#pragma once

#include "filters/stage.hpp"

namespace persona {

class Passthrough final : public Stage {
 public:
  std::string name() const override { return "passthrough"; }
  bool serial() const override { return false; }
  FrameFormat configure(const FrameFormat& input) override { return input; }
  void process(FrameRecord&) override {}
};

}  // namespace persona
