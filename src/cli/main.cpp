// persona: a real-time face puppetry filter. Every subcommand lives in its own file.
#include <cstdio>
#include <exception>

#include "cli/command.hpp"
#include "cli/exit_status.hpp"
#include "cli/interrupt.hpp"

namespace persona::cli {

Config ConfigOptions::load() const {
  Config c = Config::load_default();
  for (const auto& f : files) c.merge_file(f);
  for (const auto& s : sets) c.set(s);
  return c;
}

void add_config_options(CLI::App& cmd, ConfigOptions& opts) {
  cmd.add_option("--config", opts.files, "TOML file overriding config/default.toml (repeatable)")
      ->check(CLI::ExistingFile);
  cmd.add_option("--set", opts.sets, "Override one parameter: KEY=VALUE (repeatable)");
}

}  // namespace persona::cli

int main(int argc, char** argv) {
  CLI::App app{
      "persona: drive a face learned from photos of person B with a video of person A.\n"
      "Its output is synthetic media and is labelled as such."};
  app.require_subcommand(1);
  app.set_version_flag("--version", "persona " PERSONA_VERSION);
  persona::cli::add_build_command(app);
  persona::cli::add_inspect_command(app);
  persona::cli::add_run_command(app);
  persona::cli::add_devices_command(app);
  persona::cli::add_bench_command(app);
  persona::cli::add_eval_command(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  } catch (const persona::cli::ExitStatus& e) {
    if (*e.what()) std::fprintf(stderr, "%s\n", e.what());
    return e.code;
  } catch (const persona::cli::Interrupted& e) {
    std::fprintf(stderr, "persona: %s\n", e.what());
    return 130;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "persona: %s\n", e.what());
    return 1;
  }
  return 0;
}
