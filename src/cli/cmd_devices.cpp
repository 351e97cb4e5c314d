// persona devices: the V4L2 capture and output devices and their formats.
#include <cstdio>
#include <string>

#include "cli/command.hpp"
#include "io/v4l2/v4l2_devices.hpp"

namespace persona::cli {
namespace {

void print_formats(const char* role, const std::vector<io::V4l2FormatInfo>& formats) {
  std::printf("  %s:%s\n", role, formats.empty() ? " (formats set by the writer)" : "");
  for (const auto& f : formats) {
    std::string sizes;
    for (const auto& s : f.sizes) sizes += (sizes.empty() ? "" : " ") + s;
    std::printf("    %s  %-28s %s\n", f.fourcc.c_str(), f.description.c_str(), sizes.c_str());
  }
}

void list_devices() {
  const auto devices = io::list_v4l2_devices();
  if (devices.empty()) {
    std::printf("no V4L2 devices (/dev/video*)\n");
    return;
  }
  for (const auto& d : devices) {
    std::printf("%s  %s (%s)\n", d.path.c_str(), d.card.c_str(), d.driver.c_str());
    if (d.capture) print_formats("capture", d.capture_formats);
    if (d.output) print_formats("output", d.output_formats);
  }
}

}  // namespace

void add_devices_command(CLI::App& app) {
  CLI::App* cmd =
      app.add_subcommand("devices", "List V4L2 capture and output devices with their formats");
  cmd->callback(list_devices);
}

}  // namespace persona::cli
