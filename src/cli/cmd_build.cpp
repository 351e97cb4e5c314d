// persona build INPUT... -o MODEL: a person's model from a photo collection.
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "cli/build_pipeline.hpp"
#include "cli/command.hpp"
#include "cli/interrupt.hpp"
#include "io/atomic_file.hpp"
#include "io/model_file.hpp"

namespace persona::cli {
namespace {

struct BuildOptions {
  std::vector<std::filesystem::path> inputs;
  std::filesystem::path output;
  bool timings = false;
  ConfigOptions config;
};

void run_build(const BuildOptions& o) {
  const auto t0 = std::chrono::steady_clock::now();
  const Config cfg = o.config.load();
  // An output that cannot be written fails before any work.
  { io::AtomicFile probe(o.output); }
  const auto& stop = install_interrupt_handler();
  const BuiltModel b = build_model(o.inputs, cfg, o.output.string());
  try {
    io::write_model(b.model, o.output);
  } catch (const std::exception&) {
    if (stop) throw Interrupted();
    throw;
  }

  const double total_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (b.multi_face)
    std::fprintf(stderr,
                 "persona build: %d photos showed more than one face; the largest was used\n",
                 b.multi_face);
  std::printf("persona build: %s -> %s (%.1f s)\n", b.summary.c_str(), o.output.string().c_str(),
              total_s);
  if (o.timings) {
    std::printf("  decode+detect %.2f s (%.1f photos/s)\n", b.detect_seconds,
                b.photos / b.detect_seconds);
    for (const auto& [stage, s] : b.stage_seconds) std::printf("  %s %.2f s\n", stage.c_str(), s);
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
