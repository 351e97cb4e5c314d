// The body of `persona build`: a photo collection decoded in order, detected in parallel,
// then the collection steps. Shared by the build command and `persona bench`, which times it.
#pragma once

#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "config/config.hpp"
#include "model/persona_model.hpp"

namespace persona::cli {

struct BuiltModel {
  PersonaModel model;
  std::string summary;        // "N accepted, M rejected (reasons)", skipped files
  int photos = 0;             // photos decoded and looked at
  int multi_face = 0;         // photos with more than one face (the largest was used)
  double detect_seconds = 0;  // decode + detect
  std::map<std::string, double> stage_seconds;  // the collection steps (ModelBuilder)
};

/// Builds the model of the person in `inputs` (images, folders, videos) with a progress bar
/// on a terminal. Throws Interrupted on Ctrl-C, std::runtime_error when no face is usable.
/// `what` names the result in messages (the output file).
BuiltModel build_model(const std::vector<std::filesystem::path>& inputs, const Config& cfg,
                       const std::string& what);

}  // namespace persona::cli
