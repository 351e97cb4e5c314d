// persona run -i IN -o OUT: the streaming filter's command line; run_pipeline.cpp ties the io
// sources and sinks (files, pipes, V4L2 devices) to the flow graph of filters/ (DESIGN §5).
#include <memory>

#include "cli/command.hpp"
#include "cli/puppet_stages.hpp"
#include "cli/run_pipeline.hpp"

namespace persona::cli {

void add_run_command(CLI::App& app) {
  auto o = std::make_shared<RunOptions>();
  CLI::App* cmd = app.add_subcommand(
      "run", "Stream IN through the puppetry graph to OUT (files, URLs, '-' pipes, /dev/videoN)");
  cmd->add_option("-i,--input", o->input, "Driver video: file, URL, '-' (stdin) or /dev/videoN")
      ->required();
  cmd->add_option("-o,--output", o->output,
                  "Output: file (container from the extension), '-' (stdout) or /dev/videoN")
      ->required();
  cmd->add_option("--mode", o->mode, "What the graph does (default: run.mode)")
      ->check(CLI::IsMember(run_modes()));
  cmd->add_option("--puppet", o->puppet, "The puppet's model (persona build), for the puppet modes")
      ->check(CLI::ExistingFile);
  cmd->add_option("--driver-model", o->driver_model,
                  "The driver's model; without it, a driver file's own frames build it (cached)")
      ->check(CLI::ExistingFile);
  cmd->add_option("-f,--format", o->format,
                  "Output container: a libav muxer name, y4m or rawvideo (default: from the "
                  "name; matroska for '-')");
  cmd->add_flag("--preview", o->preview,
                "Show the output in a window (q, Esc or closing it stops the run like Ctrl-C)");
  cmd->add_option("--stats", o->stats, "Write the run's statistics as JSON to this file");
  cmd->add_option("--video-size", o->video_size,
                  "V4L2 camera size WxH (default: v4l2.width/height)");
  cmd->add_option("--framerate", o->framerate, "V4L2 camera frame rate (default: v4l2.fps)");
  cmd->add_option("--pixel-format", o->pixel_format,
                  "V4L2 camera pixel format fourcc or auto (default: v4l2.pixel_format)");
  add_config_options(*cmd, o->config);
  cmd->callback([o] { run_pipeline(*o); });
}

}  // namespace persona::cli
