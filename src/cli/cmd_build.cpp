// persona build INPUT... -o MODEL: a person's model from a photo collection.
#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include <tbb/info.h>
#include <tbb/parallel_pipeline.h>

#include "build/build_model.hpp"
#include "cli/command.hpp"
#include "cli/interrupt.hpp"
#include "cli/progress.hpp"
#include "io/atomic_file.hpp"
#include "io/collection.hpp"
#include "io/model_file.hpp"

namespace persona::cli {
namespace {

struct BuildOptions {
  std::vector<std::filesystem::path> inputs;
  std::filesystem::path output;
  bool timings = false;
  ConfigOptions config;
};

std::string summary(const PersonaModel& m, const io::PhotoCollection& c) {
  int rejected = 0;
  std::string why;
  for (const auto& [reason, count] : m.rejected) {
    rejected += count;
    why += (why.empty() ? "" : ", ") + std::to_string(count) + " " + reason;
  }
  std::string s = std::to_string(m.photos.size()) + " accepted, " + std::to_string(rejected) +
                  " rejected" + (why.empty() ? "" : " (" + why + ")");
  if (c.duplicates()) s += ", " + std::to_string(c.duplicates()) + " near-duplicate frames skipped";
  if (c.unreadable()) s += ", " + std::to_string(c.unreadable()) + " unreadable files skipped";
  return s;
}

void run_build(const BuildOptions& o) {
  const auto t0 = std::chrono::steady_clock::now();
  const Config cfg = o.config.load();
  // An output that cannot be written fails before any work.
  { io::AtomicFile probe(o.output); }
  const auto& stop = install_interrupt_handler();
  // Every parameter is checked (in the builder) before the inputs are looked at.
  ModelBuilder builder(cfg);
  io::PhotoCollection collection(o.inputs, io::CollectionParams::from_config(cfg));
  ProgressBar bar;

  // Decode in order on one thread, detect in parallel.
  const int expected = collection.expected();
  int index = 0;
  std::atomic<int> seen{0};
  const auto t_detect = std::chrono::steady_clock::now();
  tbb::parallel_pipeline(
      2 * tbb::info::default_concurrency(),
      tbb::make_filter<void, std::optional<std::pair<int, io::CollectionPhoto>>>(
          tbb::filter_mode::serial_in_order,
          [&](tbb::flow_control& fc) -> std::optional<std::pair<int, io::CollectionPhoto>> {
            if (stop) {
              fc.stop();
              return std::nullopt;
            }
            auto p = collection.next();
            if (!p) {
              fc.stop();
              return std::nullopt;
            }
            return std::make_pair(index++, std::move(*p));
          }) &
          tbb::make_filter<std::optional<std::pair<int, io::CollectionPhoto>>, void>(
              tbb::filter_mode::parallel,
              [&](const std::optional<std::pair<int, io::CollectionPhoto>>& p) {
                if (!p) return;
                builder.add_photo(p->first, p->second.name, p->second.bgr);
                bar.update("detect", ++seen, std::max(expected, seen.load()));
              }));
  const double detect_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t_detect).count();
  if (stop) throw Interrupted();
  if (builder.accepted() == 0)
    throw std::runtime_error("no usable face in " + std::to_string(seen.load()) +
                             " photos: nothing to build " + o.output.string() + " from");

  PersonaModel model;
  try {
    model = builder.finish(
        [&](std::string_view stage, int done, int total) { bar.update(stage, done, total); }, &stop);
    if (stop) throw Interrupted();
    io::write_model(model, o.output);
  } catch (const std::exception&) {
    if (stop) throw Interrupted();
    throw;
  }
  bar.finish();

  const double total_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (builder.multi_face())
    std::fprintf(stderr, "persona build: %d photos showed more than one face; the largest was used\n",
                 builder.multi_face());
  std::printf("persona build: %s -> %s (%.1f s)\n", summary(model, collection).c_str(),
              o.output.string().c_str(), total_s);
  if (o.timings) {
    std::printf("  decode+detect %.2f s (%.1f photos/s)\n", detect_s, seen / detect_s);
    for (const auto& [stage, s] : builder.stage_seconds()) std::printf("  %s %.2f s\n", stage.c_str(), s);
  }
}

}  // namespace

void add_build_command(CLI::App& app) {
  auto opts = std::make_shared<BuildOptions>();
  CLI::App* cmd = app.add_subcommand(
      "build", "Build a persona model from a photo collection (images, folders, videos)");
  cmd->add_option("inputs", opts->inputs, "Image files, folders (searched recursively) or videos")
      ->required();
  cmd->add_option("-o,--output", opts->output, "Model file to write")->required();
  cmd->add_flag("--timings", opts->timings, "Print the wall time of each stage");
  add_config_options(*cmd, opts->config);
  cmd->callback([opts] { run_build(*opts); });
}

}  // namespace persona::cli
