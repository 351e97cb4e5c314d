#include "cli/puppet_stages.hpp"

#include <atomic>
#include <cstdio>
#include <stdexcept>

#include <oneapi/tbb/task_group.h>

#include "cli/interrupt.hpp"
#include "filters/calibrate.hpp"
#include "filters/driver_flow.hpp"
#include "filters/mesh_render.hpp"
#include "filters/pose.hpp"
#include "filters/relight.hpp"
#include "filters/render.hpp"
#include "filters/synthetic_mark.hpp"
#include "filters/texture.hpp"
#include "filters/track.hpp"
#include "filters/transfer.hpp"
#include "io/model_cache.hpp"
#include "io/model_file.hpp"
#include "transfer/rest_expression.hpp"

namespace persona::cli {

const std::vector<std::string>& run_modes() {
  static const std::vector<std::string> modes = {"auto", "passthrough", "mesh",
                                                 "face", "composite",   "side-by-side"};
  return modes;
}

std::string run_mode(const std::string& option, bool have_puppet, const Config& cfg) {
  const std::string mode = option.empty()
                               ? cfg.choice("run.mode", {"auto", "passthrough", "mesh", "face",
                                                         "composite", "side-by-side"})
                               : option;
  if (mode != "auto") return mode;
  return have_puppet ? "composite" : "passthrough";
}

bool is_puppet_mode(const std::string& mode) {
  return mode == "mesh" || mode == "face" || mode == "composite" || mode == "side-by-side";
}

std::unique_ptr<PuppetModels> load_puppet_models(const std::filesystem::path& puppet,
                                                 const std::filesystem::path& driver_model,
                                                 const std::string& input, const Config& cfg) {
  if (puppet.empty())
    throw std::runtime_error("this mode needs the puppet's model: --puppet MODEL");
  auto m = std::make_unique<PuppetModels>();
  m->puppet_path = puppet;
  const io::StatusFn status = [](const std::string& line) {
    std::fprintf(stderr, "persona run: %s\n", line.c_str());
  };
  if (!driver_model.empty()) {
    if (std::filesystem::exists(puppet) && std::filesystem::exists(driver_model) &&
        std::filesystem::equivalent(puppet, driver_model))
      throw std::runtime_error(puppet.string() + ": given as both the puppet and the driver model");
    // Both read at once (each is a zlib stream to inflate); the puppet's error comes first.
    tbb::task_group read;
    read.run([&] { m->driver = io::read_model(driver_model); });
    m->puppet = io::read_model(puppet);
    read.wait();
  } else {
    m->puppet = io::read_model(puppet);
    if (input.rfind("/dev/video", 0) == 0 || input == "-") {
      // A camera's model is cached by its name; a pipe's content is not known beforehand.
      m->input = input;
      if (input != "-") m->driver_cache = io::driver_cache_path(input, cfg);
      auto cached =
          m->driver_cache.empty() ? std::nullopt : io::read_cached_model(m->driver_cache, status);
      if (!cached) {
        m->calibrate = true;
        m->calibration_wait = input == "-";
        return m;
      }
      std::fprintf(
          stderr,
          "persona run: the driver model cached for %s (%s; delete it to calibrate again)\n",
          input.c_str(), m->driver_cache.c_str());
      m->driver = std::move(*cached);
    } else {
      // Ctrl-C stops the build (it takes seconds) as it stops a run.
      const std::atomic<bool>& stop = install_interrupt_handler();
      try {
        m->driver = io::driver_model_from_video(input, cfg, status, &stop);
      } catch (const std::exception&) {
        if (stop) throw Interrupted();
        throw;
      }
    }
  }
  if (m->driver.grid.size() != m->puppet.grid.size())
    throw std::runtime_error("the driver and puppet models are on different canonical grids");
  return m;
}

namespace {

/// One calibrate stage that builds the driver's model from the first seconds of the input,
/// then runs the puppet stages for it.
std::vector<std::unique_ptr<Stage>> calibrating_stages(const std::string& mode,
                                                       const PuppetModels& m, const Config& cfg) {
  CalibrateParams params = CalibrateParams::from_config(cfg);
  params.wait = m.calibration_wait;
  auto build = [&m, mode, cfg, params](const std::vector<cv::Mat>& frames,
                                       const std::atomic<bool>& cancel) {
    std::vector<io::CollectionPhoto> photos;
    for (size_t i = 0; i < frames.size(); ++i)
      photos.push_back({m.input + "#" + std::to_string(i), frames[i]});
    char what[64];
    std::snprintf(what, sizeof what, "the first %g s", params.seconds);
    // The puppet's pixels are shared, not copied (cv::Mat).
    auto models = std::make_shared<PuppetModels>();
    models->puppet = m.puppet;
    models->puppet_path = m.puppet_path;
    models->driver = io::build_driver_model(photos, cfg, m.input + ": " + what, &cancel);
    if (models->driver.grid.size() != models->puppet.grid.size())
      throw std::runtime_error("the driver and puppet models are on different canonical grids");
    if (!m.driver_cache.empty()) io::write_model(models->driver, m.driver_cache);
    std::fprintf(stderr, "persona run: the driver's model is built%s%s\n",
                 m.driver_cache.empty() ? "" : ", cached in ", m.driver_cache.c_str());
    CalibrateStage::Built b;
    b.stages = puppet_stages(mode, *models, cfg);
    b.models = std::move(models);
    return b;
  };
  // What the puppet stages emit (RenderStage::configure): side by side doubles the width.
  auto format = [mode](FrameFormat f) {
    if (mode == "side-by-side") f.width *= 2;
    return f;
  };
  std::vector<std::unique_ptr<Stage>> stages;
  stages.push_back(std::make_unique<CalibrateStage>(params, build, format));
  return stages;
}

}  // namespace

std::vector<std::unique_ptr<Stage>> puppet_stages(const std::string& mode, const PuppetModels& m,
                                                  const Config& cfg) {
  if (!is_puppet_mode(mode)) throw std::logic_error("not a puppet mode: " + mode);
  if (m.calibrate) return calibrating_stages(mode, m, cfg);
  // The stages are independent until they run, so they are made at once: loading the
  // landmark model, the pair's correspondence flow and the texture's precomputation are
  // most of a run's start.
  const bool mesh = mode == "mesh";
  const RelightParams relight = RelightParams::from_config(cfg);
  const bool relit = !mesh && relight.strength > 0;
  std::vector<std::unique_ptr<Stage>> stages(mesh ? 5 : relit ? 7 : 6);
  const CorrespondenceParams corr = CorrespondenceParams::from_config(cfg);
  const PuppetRest rest = puppet_rest(m.puppet, m.driver, RestParams::from_config(cfg));
  tbb::task_group made;
  made.run([&] { stages[0] = std::make_unique<TrackStage>(TrackParams::from_config(cfg)); });
  made.run([&] {
    stages[1] = std::make_unique<PoseStage>(m.driver, PoseParams::from_config(cfg));
    stages[2] = std::make_unique<DriverFlowStage>(m.driver, DriverFlowParams::from_config(cfg),
                                                  LightFitParams::from_config(cfg));
  });
  made.run([&] {
    stages[3] = std::make_unique<TransferStage>(
        m.driver, m.puppet, TransferParams::from_config(cfg, m.puppet.grid), corr, rest.offset);
  });
  if (mesh) {
    made.run([&] {
      stages[4] =
          std::make_unique<MeshRenderStage>(m.puppet, m.driver, NoFaceParams::from_config(cfg));
    });
  } else {
    made.run([&] {
      try {
        stages[4] = std::make_unique<TextureStage>(m.puppet, m.driver, rest.fiducials,
                                                   TextureParams::from_config(cfg));
      } catch (const std::runtime_error& e) {  // the model's fault: name its file
        throw std::runtime_error(m.puppet_path.string() + ": " + e.what());
      }
    });
    if (relit)
      made.run([&] {
        try {
          stages[5] = std::make_unique<RelightStage>(m.puppet, relight);
        } catch (const std::runtime_error& e) {
          throw std::runtime_error(m.puppet_path.string() + ": " + e.what());
        }
      });
    made.run([&] {
      stages[relit ? 6 : 5] =
          std::make_unique<RenderStage>(m.puppet, m.driver, RenderParams::from_config(cfg, mode));
    });
  }
  made.wait();
  if (cfg.boolean("run.visible_mark"))
    stages.push_back(std::make_unique<SyntheticMarkStage>(cfg.string("run.mark_text")));
  return stages;
}

}  // namespace persona::cli
