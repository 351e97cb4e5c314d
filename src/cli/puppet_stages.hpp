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
  std::filesystem::path puppet_path;  ///< for messages
  PersonaModel driver;
  /// No driver model yet (a camera or a pipe without --driver-model): it is built from the
  /// input's first seconds (filters/calibrate.hpp) and written to `driver_cache` (unless
  /// empty); a pipe's frames wait for it, a camera's keep flowing.
  bool calibrate = false;
  bool calibration_wait = false;
  std::filesystem::path driver_cache;
  std::string input;  ///< the driver input, for messages
};

/// Every value of --mode and run.mode.
const std::vector<std::string>& run_modes();

/// The mode a run uses: --mode when given, else run.mode, where "auto" means "composite"
/// with a puppet and "passthrough" without one.
std::string run_mode(const std::string& option, bool have_puppet, const Config& cfg);

/// Modes that drive a puppet (they need --puppet and a driver model).
bool is_puppet_mode(const std::string& mode);

/// Loads the puppet, and the driver model from `driver_model`, or builds it from the driver
/// video `input` (cached), or for a camera takes the cached one; otherwise (a camera seen
/// for the first time, a pipe) the models are marked for calibration. Refuses a driver
/// model given as the puppet and models on different grids.
std::unique_ptr<PuppetModels> load_puppet_models(const std::filesystem::path& puppet,
                                                 const std::filesystem::path& driver_model,
                                                 const std::string& input, const Config& cfg);

/// track -> pose -> driver_flow -> transfer [-> texture] -> render, for a puppet mode.
std::vector<std::unique_ptr<Stage>> puppet_stages(const std::string& mode, const PuppetModels& m,
                                                  const Config& cfg);

}  // namespace persona::cli
