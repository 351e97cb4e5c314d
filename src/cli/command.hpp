// What every persona command shares: the configuration options and the registration
// of each command's subcommand (one file per command).
#pragma once

#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "config/config.hpp"

namespace persona::cli {

/// --config and --set, accepted by every subcommand.
struct ConfigOptions {
  std::vector<std::string> files;
  std::vector<std::string> sets;
  /// The defaults, then each --config file in order, then each --set.
  Config load() const;
};

void add_config_options(CLI::App& cmd, ConfigOptions& opts);

void add_build_command(CLI::App& app);
void add_inspect_command(CLI::App& app);
void add_run_command(CLI::App& app);
void add_devices_command(CLI::App& app);
void add_bench_command(CLI::App& app);
void add_eval_command(CLI::App& app);

}  // namespace persona::cli
