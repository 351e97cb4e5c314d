// `persona build`'s computation (DESIGN §3): photos in, a persona model out. Photos are
// added one by one (in parallel); finish() runs the collection steps.
#pragma once

#include <atomic>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <string_view>

#include <opencv2/core.hpp>

#include "config/config.hpp"
#include "model/persona_model.hpp"

namespace persona {

/// Progress of a long step: `done` of `total` units of the named stage.
using ProgressFn = std::function<void(std::string_view stage, int done, int total)>;

class ModelBuilder {
 public:
  /// Reads every build parameter (throws on a bad one, before any work), loads the face
  /// template and the landmark model.
  explicit ModelBuilder(const Config& cfg);
  ~ModelBuilder();

  /// Detects and checks one photo (thread-safe). `index` orders the photos in the model.
  /// Returns "" when the photo is accepted, else the reason it is rejected.
  std::string add_photo(int index, const std::string& name, const cv::Mat& bgr);

  /// Photos accepted so far.
  int accepted() const;
  /// Photos in which the detector found more than one face (the largest was used).
  int multi_face() const;

  /// The collection steps: frontalization, TPS, Collection Flow, photometric stereo and the
  /// texture bank, for every round. Throws std::runtime_error if too few photos were
  /// accepted. `cancel` is polled between steps (Ctrl-C): when set, throws.
  PersonaModel finish(const ProgressFn& progress, const std::atomic<bool>* cancel = nullptr);

  /// Wall seconds per stage of the last finish() (for the benchmark).
  const std::map<std::string, double>& stage_seconds() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Reasons add_photo gives (stable strings: the summary line and tests use them).
namespace rejection {
inline constexpr std::string_view kNoFace = "no face";
inline constexpr std::string_view kTinyFace = "tiny face";
inline constexpr std::string_view kBadFit = "bad fit";
inline constexpr std::string_view kTurnedAway = "turned away";
}  // namespace rejection

}  // namespace persona
