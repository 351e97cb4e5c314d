// The puppetry stages of `persona run` (DESIGN §4): the models they need and the stage list
// for a mode. Shared by the run and bench commands.
#pragma once

#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "config/config.hpp"
#include "filters/stage.hpp"
#include "model/persona_model.hpp"

namespace persona::cli {

/// The models a puppet run holds for its stages' lifetime.
struct PuppetModels {
  PersonaModel puppet;
  PersonaModel driver;
};

/// Every value of --mode and run.mode.
const std::vector<std::string>& run_modes();

/// The mode a run uses: --mode when given, else run.mode, where "auto" means "composite"
/// with a puppet and "passthrough" without one.
std::string run_mode(const std::string& option, bool have_puppet, const Config& cfg);

/// Modes that drive a puppet (they need --puppet and a driver model).
bool is_puppet_mode(const std::string& mode);

/// Loads the puppet, and the driver model from `driver_model`, or builds it from the driver
/// video `input` (cached; a camera needs --driver-model). Refuses a driver model given as
/// the puppet and models on different grids.
std::unique_ptr<PuppetModels> load_puppet_models(const std::filesystem::path& puppet,
                                                 const std::filesystem::path& driver_model,
                                                 const std::string& input, const Config& cfg);

/// track -> pose -> driver_flow -> transfer [-> texture] -> render, for a puppet mode.
std::vector<std::unique_ptr<Stage>> puppet_stages(const std::string& mode, const PuppetModels& m,
                                                  const Config& cfg);

}  // namespace persona::cli
